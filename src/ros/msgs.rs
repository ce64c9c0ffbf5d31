//! The ROS 2 messages quadsim speaks (the mirrors of `quadsim_core::msg`, re-exported) and their
//! CDR encoding: exactly what rmw writes and rosbag2 stores (plain XCDR1, little endian).

use serde::{Deserialize, Serialize};

pub use quadsim_core::msg::*;

/// The 4-byte encapsulation header of plain little-endian CDR (XCDR1), as rmw writes it.
pub const CDR_LE_HEADER: [u8; 4] = [0x00, 0x01, 0x00, 0x00];

/// A message serialized as rmw puts it on the wire and rosbag2 stores it: header, then body.
pub fn to_cdr<T: Serialize>(msg: &T, buf: &mut Vec<u8>) {
    buf.clear();
    buf.extend_from_slice(&CDR_LE_HEADER);
    // Writing into a Vec cannot fail, and every mirror above is plain CDR-serializable.
    cdr_encoding::to_writer::<T, byteorder::LittleEndian, _>(&mut *buf, msg)
        .expect("CDR serialization of a message mirror into memory cannot fail");
}

/// Errors decoding a CDR message (at the DDS and MCAP edges).
#[derive(Debug, thiserror::Error)]
pub enum DecodeError {
    #[error("message shorter than its 4-byte CDR header ({0} bytes)")]
    TooShort(usize),
    #[error("unsupported CDR encapsulation {0:02x?} (expected plain CDR, little endian)")]
    Encapsulation([u8; 2]),
    #[error("bad CDR body: {0}")]
    Body(String),
}

/// Decodes a message written by [`to_cdr`] (or by any rmw): plain CDR, little endian.
pub fn from_cdr<T: for<'de> Deserialize<'de>>(data: &[u8]) -> Result<T, DecodeError> {
    if data.len() < 4 {
        return Err(DecodeError::TooShort(data.len()));
    }
    if data[0..2] != [0x00, 0x01] {
        return Err(DecodeError::Encapsulation([data[0], data[1]]));
    }
    cdr_encoding::from_bytes::<T, byteorder::LittleEndian>(&data[4..])
        .map(|(m, _)| m)
        .map_err(|e| DecodeError::Body(e.to_string()))
}

/// `std_srvs/srv/Trigger` request (an empty request carries rosidl's placeholder byte).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct TriggerRequest {
    pub structure_needs_at_least_one_member: u8,
}

/// `std_srvs/srv/Trigger` response.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct TriggerResponse {
    pub success: bool,
    pub message: String,
}

/// `quadsim_msgs/srv/Step` request (see `msg/srv/Step.srv`).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct StepRequest {
    pub ticks: u32,
}

/// `quadsim_msgs/srv/Step` response.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct StepResponse {
    pub success: bool,
    pub tick: u64,
}
