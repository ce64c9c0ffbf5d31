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
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        // A tuple of bytes is written byte by byte, without a length: the body itself. It was
        // aligned from offset 0 when encoded and is written from offset 0 here.
        let mut t = s.serialize_tuple(self.0.len())?;
        for b in &self.0 {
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
}
