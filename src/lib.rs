//! quadsim: a real-time quadcopter simulator that speaks ROS 2 over DDS and records every session
//! to MCAP.
//!
//! Layers, dependencies pointing down (the core never does I/O or reads a clock):
//!
//! | layer | modules |
//! |---|---|
//! | drivers | [`runtime`] |
//! | edges | [`ros`] (messages, schemas, QoS), [`record`] (MCAP), [`config`], [`scenario`], [`yaml`] |
//! | simulator | [`sim`] |
//! | pure core | [`dynamics`], [`mixer`], [`control`], [`sensors`], [`command`], [`time`] |

pub mod command;
pub mod config;
pub mod control;
pub mod dynamics;
pub mod failsafe;
pub mod logtools;
pub mod mixer;
pub mod record;
pub mod ros;
pub mod runtime;
pub mod scenario;
pub mod sensors;
pub mod sim;
pub mod time;
pub mod yaml;
