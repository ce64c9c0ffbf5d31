//! Why the DDS side failed to start: [`NodeError`], its ros2-client or RustDDS cause
//! ([`DdsCause`]) and [`dds`], the `map_err` that names what was being made.

/// Why a node (or `quadsim replay`'s publishers) could not start.
#[derive(Debug, thiserror::Error)]
pub enum NodeError {
    /// Creating `what` (an entity, or the topic or service it is for) failed.
    #[error("DDS: {what}")]
    Dds {
        what: String,
        #[source]
        source: DdsCause,
    },
    /// A recorded channel's type name is not `pkg/msg/Type`.
    #[error("DDS: type {0} is not pkg/msg/Type")]
    TypeName(String),
    #[error("DDS: cannot start the DDS thread")]
    Thread(#[source] std::io::Error),
    #[error("DDS: the DDS thread died while starting")]
    ThreadDied,
    #[error("ROS_DOMAIN_ID must be 0..=232 (got {0:?})")]
    DomainId(String),
    #[error("DDS: a node needs at least one vehicle")]
    NoVehicle,
}

/// The ros2-client (or mio) error behind a [`NodeError::Dds`].
#[derive(Debug, thiserror::Error)]
pub enum DdsCause {
    #[error(transparent)]
    Create(#[from] ros2_client::CreateError),
    #[error(transparent)]
    Node(#[from] ros2_client::NodeCreateError),
    #[error("invalid name: {0}")]
    Name(#[from] ros2_client::names::NameError),
    #[error(transparent)]
    Io(#[from] std::io::Error),
    /// A raw RustDDS entity (the services' readers and writers).
    #[error(transparent)]
    Dds(#[from] ros2_client::dds::rustdds::dds::CreateError),
}

/// `map_err(dds(what))`: the error of creating `what`, with its cause.
pub(crate) fn dds<E: Into<DdsCause>>(what: &str) -> impl FnOnce(E) -> NodeError + '_ {
    move |e| NodeError::Dds {
        what: what.to_owned(),
        source: e.into(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn errors_name_what_failed_and_keep_the_cause() {
        let e = dds::<ros2_client::names::NameError>("/quad/pose")(
            ros2_client::names::NameError::Empty,
        );
        assert!(e.to_string().contains("/quad/pose"), "{e}");
        assert!(std::error::Error::source(&e).is_some());
    }
}
