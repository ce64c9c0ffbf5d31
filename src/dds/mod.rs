//! The DDS edge: the node's participant on its own thread ([`node`]), the bounded handoff
//! between it and the loop thread ([`link`]), servers that answer both rmw request forms
//! ([`service`]), publication of already encoded CDR ([`raw`]), what every participant shares
//! ([`error`], [`names`], [`options`]) and SROS2 from the environment ([`security`]).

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
pub mod raw;
pub mod security;
#[cfg(feature = "dds")]
pub mod service;
