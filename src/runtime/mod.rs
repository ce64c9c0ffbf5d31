//! Drivers that run the tick engine: the node's session and its clock modes (realtime pacing,
//! lockstep, fast), offline runs of a scenario, and the summary a session keeps of its frames.

pub mod driver;
#[cfg(feature = "dds")]
pub mod launch;
pub mod offline;
pub mod pacing;
pub mod session;
pub mod sim_service;
pub mod summary;
