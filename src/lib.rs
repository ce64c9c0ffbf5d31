//! quadsim: a real-time quadcopter simulator that speaks ROS 2 over DDS and records every session
//! to MCAP.
//!
//! Two crates, dependencies pointing down. The pure core is the `quadsim-core` crate (no I/O, no
//! clock: the compiler and its `tests/layers.rs` hold it to that); this crate re-exports its
//! modules under their old paths (`quadsim::sim`, `quadsim::config`, ...) and adds the edges and
//! the drivers:
//!
//! | crate | layer | modules |
//! |---|---|---|
//! | quadsim | drivers | [`runtime`] (the node's session and clock modes, offline runs), [`logtools`] |
//! | quadsim | the frame of a tick and its receivers | [`sink`] (the [`sink::Sink`] trait that `record`, `dds`, `live` and the in-memory collector implement) |
//! | quadsim | edges | [`dds`] (the DDS thread and its link with the loop), [`record`] (MCAP), [`ros`] (CDR, schemas, topics, QoS on the wire), [`files`] (reading config and scenario files), [`os`] (clocks and scheduling) |
//! | quadsim-core | the tick engine | [`engine`], [`convert`] (outputs → messages) |
//! | quadsim-core | text in, checked values out | [`config`], [`scenario`], [`keypath`], `qos` (re-exported as [`ros::qos`]) |
//! | quadsim-core | simulator | [`sim`] |
//! | quadsim-core | pure core | [`dynamics`], [`mixer`], [`control`], [`sensors`], [`command`], [`failsafe`], [`time`] |

pub use quadsim_core::{
    command, config, control, convert, dynamics, engine, failsafe, keypath, mixer, scenario,
    sensors, sim, stats, time,
};

pub mod dds;
pub mod files;
pub mod keystore;
#[cfg(feature = "live")]
pub mod live;
pub mod logtools;
pub mod os;
pub mod record;
pub mod ros;
pub mod runtime;
pub mod sink;
