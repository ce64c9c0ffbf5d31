//! Log tools over quadsim's MCAP recordings: `info` (what a file holds).

pub mod info;
mod legacy;
mod meta;
pub mod plot;
#[cfg(feature = "dds")]
pub mod replay;
mod rerun;
pub mod resim;
