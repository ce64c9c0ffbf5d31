//! The DDS edge: the node's participant on its own thread ([`node`]), the bounded handoff
//! between it and the loop thread ([`link`]), and publication of already encoded CDR ([`raw`]).

pub mod link;
#[cfg(feature = "dds")]
pub mod node;
#[cfg(feature = "dds")]
pub mod raw;
#[cfg(feature = "dds")]
pub mod service;
