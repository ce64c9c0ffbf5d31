//! A node that only publishes messages already encoded to CDR ([`CdrNode`], [`CdrPublisher`]):
//! `quadsim replay` republishes a recording through it, each topic by its recorded name and
//! `pkg/msg/Type`, each sample the recorded bytes as they are. Its topics are made as
//! ros2-client makes them (`Node::create_topic`).

use ros2_client::{Context, MessageTypeName, Name, NodeName, NodeOptions, Publisher};

use crate::dds::error::{dds, NodeError};
use crate::dds::names::split_name;
use crate::dds::options::{context_options, profile, WriterFlow};
use crate::dds::raw::RawCdr;
use crate::dds::security::Enclave;
use crate::ros::qos::Qos;

/// A participant with one node, in the root namespace, with no parameter services. Dropping it
/// drops the node, then the participant.
pub struct CdrNode {
    // Declared in drop order.
    node: ros2_client::Node,
    _ctx: Context,
}

/// A writer of one topic's messages, given as CDR.
pub struct CdrPublisher(Publisher<RawCdr>);

/// A message that could not be published (a reliable reader's window stayed full).
#[derive(Debug, thiserror::Error)]
#[error("publish: {0}")]
pub struct PublishError(String);

impl CdrNode {
    /// The node `<namespace>/<name>` on `domain_id`, secured with `enclave` when given.
    pub fn new(
        namespace: &str,
        name: &str,
        domain_id: u16,
        enclave: Option<&Enclave>,
    ) -> Result<Self, NodeError> {
        let ctx =
            Context::with_options(context_options(domain_id, enclave)).map_err(dds("context"))?;
        let node = ctx
            .new_node(
                NodeName::new(namespace, name).map_err(dds("node name"))?,
                NodeOptions::new().start_parameter_services(false),
            )
            .map_err(dds("node"))?;
        Ok(CdrNode { node, _ctx: ctx })
    }

    /// A writer of `topic` (absolute) of type `type_name` (`pkg/msg/Type`), its QoS `qos` and
    /// behaving as `flow` says.
    pub fn publisher(
        &mut self,
        topic: &str,
        type_name: &str,
        qos: &Qos,
        flow: WriterFlow,
    ) -> Result<CdrPublisher, NodeError> {
        let (pkg, ty) = type_name
            .split_once("/msg/")
            .ok_or_else(|| NodeError::TypeName(type_name.to_owned()))?;
        let (ns, base) = split_name(topic);
        let p = profile(qos, flow);
        let t = self
            .node
            .create_topic(
                &Name::new(ns, base).map_err(dds(topic))?,
                MessageTypeName::new(pkg, ty),
                &p,
            )
            .map_err(dds(topic))?;
        let w = self
            .node
            .create_publisher(&t, Some(p))
            .map_err(dds(topic))?;
        Ok(CdrPublisher(w))
    }
}

impl CdrPublisher {
    /// Publishes `cdr`, a whole message as [`crate::ros::msgs::to_cdr`] writes it (its 4-byte
    /// encapsulation header first), copying its body.
    pub fn publish(&self, cdr: &[u8]) -> Result<(), PublishError> {
        self.send(RawCdr::of(cdr))
    }

    /// [`publish`](Self::publish), taking the message's buffer: its body is published in it.
    pub fn publish_owned(&self, mut cdr: Vec<u8>) -> Result<(), PublishError> {
        cdr.drain(..cdr.len().min(4));
        self.send(RawCdr(cdr))
    }

    fn send(&self, body: RawCdr) -> Result<(), PublishError> {
        self.0
            .publish(body)
            .map_err(|e| PublishError(format!("{e:?}")))
    }
}
