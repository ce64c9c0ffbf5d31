//! Drivers that turn the pure simulator into runs: offline (as fast as possible, from a scenario).

pub mod offline;
pub mod os;
pub mod pacing;
pub mod stats;
