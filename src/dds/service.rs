//! A ROS 2 service server that answers both request/reply forms at once, detected per request:
//! rmw_fastrtps_cpp (Jazzy's default; "enhanced": the bare request, its identity in the RTPS
//! inline QoS as a related sample identity) and rmw_cyclonedds_cpp (a 16-byte header
//! {client guid, sequence} before the request, no identity in the QoS). ROS 2 itself does not
//! serve one client vendor from another's server; quadsim does, with no setting.
//!
//! Built on a raw-bytes RustDDS reader/writer pair (ros2-client's servers are hard-wired to one
//! form). Its two endpoints are made outside the ros2-client node: [`DualServer::guids`] names
//! them for the node's `ros_discovery_info` entry (`src/dds/node/entities.rs`).

use ros2_client::dds::rustdds::{
    self,
    no_key::{DataWriter, DeserializerAdapter, SimpleDataReader},
    policy, DomainParticipant, QosPolicies, QosPolicyBuilder, RTPSEntity, RepresentationIdentifier,
    SampleIdentity, SequenceNumber, TopicKind, WriteOptionsBuilder, GUID,
};
use rustdds::dds::adapters::no_key::{Decode, DefaultDecoder};

use crate::dds::raw::RawCdr;
use crate::ros::schema::{type_hash_user_data, SrvType};

/// The request/reply form a request came in, and what its reply must carry.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ReplyTo {
    /// rmw_fastrtps: reply with the related sample identity {client's reply reader, request's
    /// sequence number}; `reader`: that reply reader, when the request named it, and the only
    /// reader the reply goes to (other clients, of either form, never see it).
    Enhanced {
        id: SampleIdentity,
        reader: Option<GUID>,
    },
    /// rmw_cyclonedds (and ros2-client's Cyclone mapping): echo the header before the reply.
    Header([u8; 16]),
}

/// A request's body (without any header): CDR with its 4-byte encapsulation header, as
/// `ros::msgs::from_cdr` reads it.
#[derive(Debug)]
pub struct Request {
    pub reply_to: ReplyTo,
    pub cdr: Vec<u8>,
}

/// Why a request could not be read.
#[derive(Debug, thiserror::Error)]
pub enum ServiceError {
    #[error("reading the request: {0}")]
    Read(String),
    #[error("a {0}-byte request with neither a 16-byte header nor a related sample identity")]
    NoIdentity(usize),
    #[error("writing the reply: {0}")]
    Write(String),
}

/// eProsima's RTPS vendor id (the first two bytes of a Fast DDS GUID prefix).
const VENDOR_EPROSIMA: [u8; 2] = [0x01, 0x0f];

/// Which form `body` (the request's payload, encapsulation header excluded) came in: Fast DDS
/// writers use the enhanced form; any other writer the header form when the body has room
/// for the header, else the enhanced form when it sent an identity.
pub fn form(
    writer: GUID,
    rsi: Option<SampleIdentity>,
    own: SampleIdentity,
    body: &[u8],
) -> Option<(ReplyTo, &[u8])> {
    let enhanced = |rsi: SampleIdentity| {
        // Fast DDS names its reply reader and leaves the sequence number unknown: the request
        // is then identified by its own sequence number.
        let named = rsi.sequence_number == SequenceNumber::UNKNOWN;
        ReplyTo::Enhanced {
            id: SampleIdentity {
                writer_guid: rsi.writer_guid,
                sequence_number: if named {
                    own.sequence_number
                } else {
                    rsi.sequence_number
                },
            },
            reader: named.then_some(rsi.writer_guid),
        }
    };
    let fast_dds = writer.to_bytes()[..2] == VENDOR_EPROSIMA;
    match (fast_dds, rsi, body.len() >= 16) {
        (true, Some(rsi), _) => Some((enhanced(rsi), body)),
        (true, None, _) => Some((enhanced(own), body)),
        (false, _, true) => {
            let mut h = [0u8; 16];
            h.copy_from_slice(&body[..16]);
            Some((ReplyTo::Header(h), &body[16..]))
        }
        (false, Some(rsi), false) => Some((enhanced(rsi), body)),
        (false, None, false) => None,
    }
}

/// A payload as bytes (encapsulation header excluded) and its encoding.
pub struct Bytes(Vec<u8>);

pub struct BytesAdapter;

#[derive(Clone)]
pub struct BytesDecoder;

impl Decode<'_, Bytes> for BytesDecoder {
    type Error = std::convert::Infallible;
    fn decode_bytes(self, b: &[u8], _: RepresentationIdentifier) -> Result<Bytes, Self::Error> {
        Ok(Bytes(b.to_vec()))
    }
}

impl DeserializerAdapter<Bytes> for BytesAdapter {
    type Error = std::convert::Infallible;
    type Decoded = Bytes;
    fn supported_encodings() -> &'static [RepresentationIdentifier] {
        &[RepresentationIdentifier::CDR_LE]
    }
    fn transform_decoded(d: Bytes) -> Bytes {
        d
    }
}

impl DefaultDecoder<Bytes> for BytesAdapter {
    type Decoder = BytesDecoder;
    const DECODER: BytesDecoder = BytesDecoder;
}

type Writer = DataWriter<RawCdr, rustdds::serialization::CDRSerializerAdapter<RawCdr>>;

/// One service: its request reader (a mio source) and reply writer.
pub struct DualServer {
    pub requests: SimpleDataReader<Bytes, BytesAdapter>,
    replies: Writer,
}

/// Reliable, volatile, keep last 10: the services' QoS in both RMWs.
fn qos() -> QosPolicies {
    QosPolicyBuilder::new()
        .reliability(policy::Reliability::Reliable {
            max_blocking_time: rustdds::Duration::ZERO,
        })
        .durability(policy::Durability::Volatile)
        .history(policy::History::KeepLast { depth: 10 })
        .build()
}

impl DualServer {
    /// The service `name` (absolute, e.g. `/quad/quadsim/reset`) of type `ty`; both endpoints
    /// announce its type hash in USER_DATA, as Jazzy's rmw does.
    pub fn new(
        dp: &DomainParticipant,
        name: &str,
        ty: &SrvType,
    ) -> rustdds::dds::CreateResult<Self> {
        let (pkg, ty_name) = ty.parts();
        let q = qos().with_user_data(type_hash_user_data(ty.hash));
        let dds_type = |part: &str| format!("{pkg}::srv::dds_::{ty_name}_{part}_");
        let rq = dp.create_topic(
            format!("rq{name}Request"),
            dds_type("Request"),
            &q,
            TopicKind::NoKey,
        )?;
        let rr = dp.create_topic(
            format!("rr{name}Reply"),
            dds_type("Response"),
            &q,
            TopicKind::NoKey,
        )?;
        let requests = dp
            .create_subscriber(&q)?
            .create_simple_datareader_no_key::<Bytes, BytesAdapter>(&rq, Some(q.clone()))?;
        let replies = dp
            .create_publisher(&q)?
            .create_datawriter_no_key_cdr::<RawCdr>(&rr, Some(q))?;
        Ok(DualServer { requests, replies })
    }

    /// Its request reader's and reply writer's GUIDs (for the node's `ros_discovery_info`).
    pub fn guids(&self) -> (GUID, GUID) {
        (self.requests.guid(), self.replies.guid())
    }

    /// The next request, if one is waiting.
    pub fn receive(&self) -> Result<Option<Request>, ServiceError> {
        self.requests.drain_read_notifications();
        let Some(dcc) = self
            .requests
            .try_take_one()
            .map_err(|e| ServiceError::Read(e.to_string()))?
        else {
            return Ok(None);
        };
        let own = SampleIdentity {
            writer_guid: dcc.writer_guid(),
            sequence_number: dcc.sequence_number,
        };
        let rsi = dcc.related_sample_identity();
        let writer = dcc.writer_guid();
        let Bytes(body) = dcc.into_value();
        let (reply_to, req) =
            form(writer, rsi, own, &body).ok_or(ServiceError::NoIdentity(body.len()))?;
        let mut cdr = Vec::with_capacity(4 + req.len());
        cdr.extend_from_slice(&[0x00, 0x01, 0x00, 0x00]);
        cdr.extend_from_slice(req);
        Ok(Some(Request { reply_to, cdr }))
    }

    /// Replies to `to` with `cdr` (a whole message, as `ros::msgs::to_cdr` writes it).
    pub fn reply(&self, to: ReplyTo, cdr: &[u8]) -> Result<(), ServiceError> {
        let body = cdr.get(4..).unwrap_or_default();
        let (msg, opts) = match to {
            ReplyTo::Enhanced { id, reader } => {
                let opts = WriteOptionsBuilder::new().related_sample_identity(id);
                let opts = match reader {
                    Some(r) => opts.to_single_reader(r),
                    None => opts,
                };
                (RawCdr(body.to_vec()), opts)
            }
            ReplyTo::Header(h) => {
                let mut b = h.to_vec();
                b.extend_from_slice(body);
                (RawCdr(b), WriteOptionsBuilder::new())
            }
        };
        self.replies
            .write_with_options(msg, opts.build())
            .map(|_| ())
            .map_err(|e| ServiceError::Write(e.to_string()))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn guid(vendor: [u8; 2]) -> GUID {
        let mut b = [7u8; 16];
        b[..2].copy_from_slice(&vendor);
        GUID::from_bytes(b)
    }

    fn id(g: GUID, seq: i64) -> SampleIdentity {
        SampleIdentity {
            writer_guid: g,
            sequence_number: SequenceNumber::new(seq),
        }
    }

    #[test]
    fn fast_dds_requests_are_answered_to_their_reply_reader_and_own_sequence_number() {
        let (w, reader) = (guid(VENDOR_EPROSIMA), guid([9, 9]));
        let rsi = SampleIdentity {
            writer_guid: reader,
            sequence_number: SequenceNumber::UNKNOWN,
        };
        let body = [5u8, 0, 0, 0];
        let (to, req) = form(w, Some(rsi), id(w, 42), &body).unwrap();
        let to_reader = |seq| ReplyTo::Enhanced {
            id: id(reader, seq),
            reader: Some(reader),
        };
        assert_eq!(to, to_reader(42));
        assert_eq!(req, &body);
        // Even a request of 16 bytes or more is not mistaken for the header form.
        let long = [1u8; 24];
        let (to, req) = form(w, Some(rsi), id(w, 3), &long).unwrap();
        assert_eq!((to, req.len()), (to_reader(3), 24));
        // A request identified by its own sample identity: the reply names it and goes to
        // every reply reader (the client's is not known).
        let (to, _) = form(w, None, id(w, 7), &body).unwrap();
        assert_eq!(
            to,
            ReplyTo::Enhanced {
                id: id(w, 7),
                reader: None
            }
        );
    }

    #[test]
    fn cyclone_requests_echo_their_header() {
        let w = guid([0x01, 0x10]);
        let mut body = vec![0xAB; 16];
        body.extend_from_slice(&[10, 0, 0, 0]);
        let (to, req) = form(w, None, id(w, 1), &body).unwrap();
        assert_eq!(to, ReplyTo::Header([0xAB; 16]));
        assert_eq!(req, &[10, 0, 0, 0]);
        // A short request from a non-Fast-DDS writer with no identity cannot be answered.
        assert!(form(w, None, id(w, 1), &[0u8; 4]).is_none());
    }
}
