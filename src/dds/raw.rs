//! [`RawCdr`]: a message already encoded to CDR, published as is.

use serde::ser::SerializeTuple;

/// A CDR message body (without its 4-byte encapsulation header, which the writer adds):
/// serializes to exactly its bytes.
#[derive(Clone, Debug, Default)]
pub struct RawCdr(pub Vec<u8>);

impl RawCdr {
    /// The body of `cdr`, a whole message as [`crate::ros::msgs::to_cdr`] writes it.
    pub fn of(cdr: &[u8]) -> Self {
        RawCdr(cdr.get(4..).unwrap_or_default().to_vec())
    }
}

impl serde::Serialize for RawCdr {
    /// The body as a tuple, written without a length: eight bytes at a time as little-endian
    /// `u64`s, then the last few bytes one by one. The body was aligned from offset 0 when
    /// encoded and is written from offset 0 here, so every `u64` falls on a multiple of 8 and
    /// no padding goes in. This holds for little-endian CDR only, which is what ros2-client's
    /// writers (`DataWriterCdr`: `CDRSerializerAdapter<_, LittleEndian>`) and
    /// [`crate::ros::msgs::to_cdr`] write. One element per byte cost the DDS thread about a
    /// quarter of its time at 400 k messages a second.
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        let words = self.0.chunks_exact(8);
        let tail = words.remainder();
        let mut t = s.serialize_tuple(words.len() + tail.len())?;
        for w in words {
            let w: [u8; 8] = w.try_into().expect("chunks_exact(8)");
            t.serialize_element(&u64::from_le_bytes(w))?;
        }
        for b in tail {
            t.serialize_element(b)?;
        }
        t.end()
    }
}

impl<'de> serde::Deserialize<'de> for RawCdr {
    fn deserialize<D: serde::Deserializer<'de>>(_: D) -> Result<Self, D::Error> {
        Err(serde::de::Error::custom("raw CDR is only published"))
    }
}

impl ros2_client::Message for RawCdr {}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ros::msgs::{from_cdr, to_cdr, Imu, PoseStamped};

    #[test]
    fn a_body_serializes_to_exactly_its_bytes() {
        let mut pose = PoseStamped::default();
        pose.header.frame_id = "world".into();
        pose.pose.position.z = 2.5;
        let mut imu = Imu::default();
        imu.header.frame_id = "base_link".into();
        for cdr in [
            {
                let mut b = Vec::new();
                to_cdr(&pose, &mut b);
                b
            },
            {
                let mut b = Vec::new();
                to_cdr(&imu, &mut b);
                b
            },
        ] {
            let mut again = Vec::new();
            to_cdr(&RawCdr::of(&cdr), &mut again);
            assert_eq!(again, cdr);
        }
        let mut b = Vec::new();
        to_cdr(&pose, &mut b);
        assert_eq!(from_cdr::<PoseStamped>(&b).ok(), Some(pose));
    }

    // What a ros2-client writer puts on the wire (RustDDS's little-endian CDR adapter) is the
    // body, byte for byte, whatever its length modulo 8.
    #[test]
    fn a_writer_serializes_a_body_to_exactly_its_bytes() {
        use ros2_client::dds::rustdds::no_key::SerializerAdapter;
        use ros2_client::dds::rustdds::serialization::CDRSerializerAdapter;
        for len in [0, 1, 7, 8, 9, 15, 16, 17, 301] {
            let body: Vec<u8> = (0..len).map(|i| (i * 37 % 251) as u8).collect();
            let out = CDRSerializerAdapter::<RawCdr, byteorder::LittleEndian>::to_bytes(&RawCdr(
                body.clone(),
            ));
            assert_eq!(out.expect("serializes").as_ref(), &body[..], "length {len}");
        }
    }
}
