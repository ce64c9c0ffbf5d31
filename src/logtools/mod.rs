//! Log tools over quadsim's MCAP recordings: `info` (what a file holds).

pub mod info;
pub mod replay;
pub mod resim;
