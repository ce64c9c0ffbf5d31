//! The ROS 2 formats: the messages (CDR on the wire and in the log), their `.msg` schemas, the
//! topic names and their remapping, QoS on the wire and the ROS command-line arguments. No I/O:
//! the DDS node is in [`crate::dds`], the recorder in [`crate::record`].

pub mod args;
pub use quadsim_core::convert;
pub mod encoded;
pub mod inputs;
pub mod msgs;
pub mod outputs;
pub mod params;
pub mod qos;
pub mod remap;
pub mod schema;
pub mod sim_interfaces;
pub mod simulate_steps;
pub mod topics;
#[cfg(test)]
mod type_hash;
pub mod urdf;
