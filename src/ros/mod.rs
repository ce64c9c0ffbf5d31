//! The ROS 2 edge: message mirrors (serde, CDR on the wire), their `.msg` schemas, and the
//! conversion from simulator outputs to the published messages.

pub mod args;
pub mod convert;
pub mod msgs;
#[cfg(feature = "dds")]
pub mod node;
pub mod qos;
pub mod schema;
pub mod topics;
#[cfg(test)]
mod type_hash;
