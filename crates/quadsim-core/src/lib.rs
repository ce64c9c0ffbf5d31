//! quadsim-core: the pure core of quadsim, the quadcopter simulator. No I/O, no clock, no
//! threads: it turns text into checked values and a state and a command into the next state.
//! The `quadsim` crate (drivers, DDS, recording, log tools, CLI) depends on it, never the other
//! way, and re-exports these modules under its own name (`quadsim::sim`, `quadsim::config`, ...).
//! `tests/layers.rs` holds it to that: no source file or manifest here names ros2-client, mcap,
//! clap, tokio, libc, anyhow or `std::{fs, time, thread, net, process}`.
//!
//! Layers, dependencies pointing down:
//!
//! | layer | modules |
//! |---|---|
//! | text in, checked values out | [`config`] (types, parsing, overlays, validation), [`scenario`], [`keypath`] (strict parsing and validation with key-path errors), [`qos`] (the config's QoS types) |
//! | tick engine: N vehicles, commands, watchdogs, messages, cadence | [`engine`], [`convert`] (outputs → messages), [`msg`] (the ROS 2 message mirrors, plain data) |
//! | simulator | [`sim`] |
//! | statistics | [`stats`] (lateness histograms, no allocation per sample) |
//! | model | [`dynamics`], [`mixer`], [`control`], [`sensors`], [`command`], [`failsafe`], [`time`] |

pub mod command;
pub mod config;
pub mod control;
pub mod convert;
pub mod dynamics;
pub mod engine;
pub mod failsafe;
pub mod keypath;
pub mod mixer;
pub mod msg;
pub mod qos;
pub mod scenario;
pub mod sensors;
pub mod sim;
pub mod stats;
pub mod time;
