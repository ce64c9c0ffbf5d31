//! The DDS edge, the only part of quadsim that names ros2-client and RustDDS: the node's
//! participant on its own thread ([`node`]), the bounded handoff between it and the loop
//! thread ([`link`]), a node that republishes recorded CDR for `quadsim replay`
//! ([`publisher`]), servers that answer both rmw request forms ([`service`]), publication of
//! already encoded CDR ([`raw`]), what every participant shares ([`error`], [`names`],
//! [`options`]), SROS2 from the environment ([`security`]), and the loop's sink into the link
//! ([`sink`]).

#[cfg(feature = "dds")]
pub mod error;
pub mod link;
#[cfg(feature = "dds")]
pub mod names;
#[cfg(feature = "dds")]
pub mod node;
#[cfg(feature = "dds")]
pub mod options;
#[cfg(feature = "dds")]
pub mod publisher;
#[cfg(feature = "dds")]
pub mod raw;
pub mod security;
#[cfg(feature = "dds")]
pub mod service;
pub mod sink;

/// The log filter the binary starts from (`RUST_LOG` replaces it): quadsim at info, everything
/// else at warn, and the DDS stack's known noise (RustDDS's UDP sender and keyed writers,
/// ros2-client's distribution checks) at error.
pub const DEFAULT_LOG_FILTER: &str = "warn,quadsim=info,rustdds::network::udp_sender=error,\
     rustdds::dds::with_key::datawriter=error,ros2_client::distributions=error";
