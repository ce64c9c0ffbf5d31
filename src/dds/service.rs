//! A ROS 2 service server that answers both request/reply forms at once, detected per request:
//! rmw_fastrtps_cpp (Jazzy's default; "enhanced": the bare request, its identity in the RTPS
//! inline QoS as a related sample identity) and rmw_cyclonedds_cpp (a 16-byte header
//! {client guid, sequence} before the request, no identity in the QoS). ROS 2 itself does not
//! serve one client vendor from another's server; quadsim does, with no setting.
//!
//! A reply waits, bounded, until the reply writer has matched the client's reply reader (a
//! client that calls at once after it found the service may not be matched yet, and a reply
//! written before then never reaches it: rmw_cyclonedds' own servers wait for it too): see
//! [`DualServer::reply`] and [`DualServer::flush`].
//!
//! Built on a raw-bytes RustDDS reader/writer pair (ros2-client's servers are hard-wired to one
//! form). Its two endpoints are made outside the ros2-client node: [`DualServer::guids`] names
//! them for the node's `ros_discovery_info` entry (`src/dds/node/entities.rs`).

use std::cell::RefCell;
use std::collections::HashSet;
use std::time::{Duration, Instant};

use ros2_client::dds::rustdds::{
    self,
    no_key::{DataWriter, DeserializerAdapter, SimpleDataReader},
    policy, DataWriterStatus, DomainParticipant, QosPolicies, QosPolicyBuilder, RTPSEntity,
    RepresentationIdentifier, SampleIdentity, SequenceNumber, StatusEvented, TopicKind,
    WriteOptions, WriteOptionsBuilder, GUID,
};
use rustdds::dds::adapters::no_key::{Decode, DefaultDecoder};

use crate::dds::raw::RawCdr;
use crate::ros::schema::{parts, type_hash_user_data, SrvType};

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
    /// rmw_cyclonedds (and ros2-client's Cyclone mapping): echo the header before the reply;
    /// `client`: the request's writer (the client's reply reader is in its participant).
    Header { header: [u8; 16], client: GUID },
}

impl ReplyTo {
    /// Whether the reply can reach its client: the client's reply reader is among the reply
    /// writer's `matched` readers (a reader the request named; else any reader of the
    /// requester's participant, as rmw_cyclonedds' servers check).
    fn reaches(&self, matched: &HashSet<GUID>) -> bool {
        let of = |g: &GUID| matched.iter().any(|r| r.prefix == g.prefix);
        match self {
            ReplyTo::Enhanced {
                reader: Some(r), ..
            } => matched.contains(r),
            ReplyTo::Enhanced { id, reader: None } => of(&id.writer_guid),
            ReplyTo::Header { client, .. } => of(client),
        }
    }
}

/// How long a reply waits for its client's reply reader to match before it is written
/// anyway (and counted, [`Flushed::unmatched`]).
pub const MATCH_WAIT: Duration = Duration::from_secs(5);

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
            let mut header = [0u8; 16];
            header.copy_from_slice(&body[..16]);
            Some((
                ReplyTo::Header {
                    header,
                    client: writer,
                },
                &body[16..],
            ))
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

/// One service: its request reader (a mio source) and reply writer, the readers that writer
/// has matched, and the replies waiting for theirs.
pub struct DualServer {
    pub requests: SimpleDataReader<Bytes, BytesAdapter>,
    replies: Writer,
    matched: RefCell<HashSet<GUID>>,
    held: RefCell<Vec<Held>>,
}

/// A reply waiting for its client's reply reader.
struct Held {
    to: ReplyTo,
    msg: RawCdr,
    since: Instant,
}

/// What [`DualServer::flush`] wrote: replies whose client matched, and replies written
/// unmatched after [`MATCH_WAIT`].
#[derive(Debug, Default, PartialEq, Eq)]
pub struct Flushed {
    pub sent: u64,
    pub unmatched: u64,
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
    /// The service `name` (absolute, e.g. `/quad/quadsim/reset`) of type `ty`; the request
    /// reader announces `<Type>_Request`'s type hash in USER_DATA and the reply writer
    /// `<Type>_Response`'s, as Jazzy's rmw does.
    pub fn new(
        dp: &DomainParticipant,
        name: &str,
        ty: &SrvType,
    ) -> rustdds::dds::CreateResult<Self> {
        let (pkg, kind, ty_name) = parts(ty.name);
        // Each endpoint announces its own message's hash, as Jazzy's rmw does.
        let rq_q = qos().with_user_data(type_hash_user_data(ty.request));
        let rr_q = qos().with_user_data(type_hash_user_data(ty.response));
        let dds_type = |part: &str| format!("{pkg}::{kind}::dds_::{ty_name}_{part}_");
        let rq = dp.create_topic(
            format!("rq{name}Request"),
            dds_type("Request"),
            &rq_q,
            TopicKind::NoKey,
        )?;
        let rr = dp.create_topic(
            format!("rr{name}Reply"),
            dds_type("Response"),
            &rr_q,
            TopicKind::NoKey,
        )?;
        let requests = dp
            .create_subscriber(&rq_q)?
            .create_simple_datareader_no_key::<Bytes, BytesAdapter>(&rq, Some(rq_q.clone()))?;
        let replies = dp
            .create_publisher(&rr_q)?
            .create_datawriter_no_key_cdr::<RawCdr>(&rr, Some(rr_q))?;
        Ok(DualServer {
            requests,
            replies,
            matched: RefCell::default(),
            held: RefCell::default(),
        })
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

    /// Replies to `to` with `cdr` (a whole message, as `ros::msgs::to_cdr` writes it): at once
    /// when the client's reply reader is matched, else held for [`DualServer::flush`].
    pub fn reply(&self, to: ReplyTo, cdr: &[u8], now: Instant) -> Result<(), ServiceError> {
        let body = cdr.get(4..).unwrap_or_default();
        let msg = match to {
            ReplyTo::Enhanced { .. } => RawCdr(body.to_vec()),
            ReplyTo::Header { header, .. } => {
                let mut b = header.to_vec();
                b.extend_from_slice(body);
                RawCdr(b)
            }
        };
        self.update_matched();
        if to.reaches(&self.matched.borrow()) {
            return self.send(to, msg);
        }
        self.held.borrow_mut().push(Held {
            to,
            msg,
            since: now,
        });
        Ok(())
    }

    /// Writes `msg` to its client: the related sample identity and the named reader for the
    /// enhanced form; for the header form, to each matched reply reader of the client's
    /// participant (so that no other client, of either form, sees it: a Fast DDS client's
    /// reply reader would refuse it as too large, and log so), or to every reader if none is
    /// matched (the bound ran out).
    fn send(&self, to: ReplyTo, msg: RawCdr) -> Result<(), ServiceError> {
        match to {
            ReplyTo::Enhanced { id, reader } => {
                let opts = WriteOptionsBuilder::new().related_sample_identity(id);
                let opts = match reader {
                    Some(r) => opts.to_single_reader(r),
                    None => opts,
                };
                self.write(msg, opts.build())
            }
            ReplyTo::Header { client, .. } => {
                let targets: Vec<GUID> = (self.matched.borrow().iter())
                    .filter(|r| r.prefix == client.prefix)
                    .copied()
                    .collect();
                if targets.is_empty() {
                    return self.write(msg, WriteOptionsBuilder::new().build());
                }
                for r in targets {
                    let opts = WriteOptionsBuilder::new().to_single_reader(r).build();
                    self.write(msg.clone(), opts)?;
                }
                Ok(())
            }
        }
    }

    /// Writes every held reply whose client has matched since, and those held longer than
    /// [`MATCH_WAIT`] (to whoever is matched: counted as unmatched). Also keeps the matched set
    /// current, so it is called on every pass of the DDS thread.
    pub fn flush(&self, now: Instant) -> (Flushed, Vec<ServiceError>) {
        self.update_matched();
        let mut done = Flushed::default();
        let mut errors = Vec::new();
        if self.held.borrow().is_empty() {
            return (done, errors);
        }
        let held = std::mem::take(&mut *self.held.borrow_mut());
        for h in held {
            let reaches = h.to.reaches(&self.matched.borrow());
            if !reaches && now.duration_since(h.since) < MATCH_WAIT {
                self.held.borrow_mut().push(h);
                continue;
            }
            match self.send(h.to, h.msg) {
                Ok(()) if reaches => done.sent += 1,
                Ok(()) => done.unmatched += 1,
                Err(e) => errors.push(e),
            }
        }
        (done, errors)
    }

    /// Takes the reply writer's match events into the matched set.
    fn update_matched(&self) {
        let mut matched = self.matched.borrow_mut();
        while let Some(status) = self.replies.try_recv_status() {
            if let DataWriterStatus::PublicationMatched {
                current, reader, ..
            } = status
            {
                if current.count_change() > 0 {
                    matched.insert(reader);
                } else if current.count_change() < 0 {
                    matched.remove(&reader);
                }
            }
        }
    }

    fn write(&self, msg: RawCdr, opts: WriteOptions) -> Result<(), ServiceError> {
        self.replies
            .write_with_options(msg, opts)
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
    fn a_reply_reaches_its_client_once_the_clients_reply_reader_is_matched() {
        let client = guid([0x01, 0x10]); // the request's writer
        let mut reply_reader = client;
        reply_reader.entity_id = GUID::from_bytes([3u8; 16]).entity_id;
        let other = guid([0x01, 0x0f]);
        let header = ReplyTo::Header {
            header: [0; 16],
            client,
        };
        let named = ReplyTo::Enhanced {
            id: id(reply_reader, 1),
            reader: Some(reply_reader),
        };
        let own = ReplyTo::Enhanced {
            id: id(client, 1),
            reader: None,
        };
        let none = HashSet::new();
        let others = HashSet::from([other]);
        let theirs = HashSet::from([other, reply_reader]);
        for to in [header, named, own] {
            assert!(!to.reaches(&none), "{to:?}");
            assert!(!to.reaches(&others), "{to:?}");
            assert!(to.reaches(&theirs), "{to:?}");
        }
        // A named reader must be that reader, not another of its participant.
        let sibling = HashSet::from([client]);
        assert!(!named.reaches(&sibling));
        assert!(header.reaches(&sibling));
    }

    #[test]
    fn cyclone_requests_echo_their_header() {
        let w = guid([0x01, 0x10]);
        let mut body = vec![0xAB; 16];
        body.extend_from_slice(&[10, 0, 0, 0]);
        let (to, req) = form(w, None, id(w, 1), &body).unwrap();
        let header = [0xAB; 16];
        assert_eq!(to, ReplyTo::Header { header, client: w });
        assert_eq!(req, &[10, 0, 0, 0]);
        // A short request from a non-Fast-DDS writer with no identity cannot be answered.
        assert!(form(w, None, id(w, 1), &[0u8; 4]).is_none());
    }
}
