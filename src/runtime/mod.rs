//! Drivers that turn the pure simulator into runs: offline (as fast as possible, from a scenario).

pub mod driver;
#[cfg(feature = "dds")]
pub mod launch;
pub mod link;
pub mod offline;
pub mod os;
pub mod pacing;
pub mod session;
pub mod stats;
