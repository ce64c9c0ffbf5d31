//! The DDS edge: the node's participant on its own thread ([`node`]), the bounded handoff
//! between it and the loop thread ([`link`]), publication of already encoded CDR ([`raw`]), and
//! SROS2 from the environment ([`security`]), and the loop's sink into the link ([`sink`]).

pub mod link;
#[cfg(feature = "dds")]
pub mod node;
#[cfg(feature = "dds")]
pub mod raw;
pub mod security;
#[cfg(feature = "dds")]
pub mod service;
pub mod sink;
