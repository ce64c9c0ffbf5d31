//! The services' side of the DDS thread: the [`Service`] trait that every service family
//! implements (a request decoded into a typed request, handled at once or handed to the loop,
//! a typed reply encoded), and [`Calls`], which serves one server of a family and keeps every
//! request handed to the loop in one table of pending replies, answered when the loop's
//! [`Reply`] with its token comes back. Each server answers both rmw request forms
//! ([`DualServer`]).

use std::collections::HashMap;
use std::time::Instant;

use crate::dds::link::{DdsEnd, Reply, Request};
use crate::dds::service::{DualServer, ReplyTo, MATCH_WAIT};

use super::drain::{drain, RateLimit};
use super::entities::Entities;
use super::report::DdsReport;

/// One family of services (`~/reset`, `~/step`, the parameter services, the Simulation
/// Interfaces services): what its requests and replies are and what becomes of a request.
pub(super) trait Service {
    /// A request as decoded.
    type Request;
    /// A reply, before it is encoded.
    type Reply;

    /// Its name in warnings (`~/<name>`).
    fn name(&self) -> &str;

    /// Decodes a request's CDR (its encapsulation header first).
    fn decode(&self, cdr: Vec<u8>) -> Result<Self::Request, String>;

    /// Answers `req` at once, or hands it to the loop as a request with `token` (the token is
    /// taken only then).
    fn handle(&mut self, req: Self::Request, token: u64) -> Result<Handled<Self::Reply>, String>;

    /// The reply in the loop's answer to a request this family handed it (`None`: the answer
    /// is not of this family, and nothing is sent).
    fn reply_of(reply: Reply) -> Option<Self::Reply>;

    /// Encodes a reply as a whole message, as `ros::msgs::to_cdr` writes it.
    fn encode(reply: &Self::Reply, cdr: &mut Vec<u8>);
}

/// What became of a request.
pub(super) enum Handled<R> {
    /// Answered with `reply`; `news` goes to the loop (accepted parameter changes).
    Now { reply: R, news: Option<Request> },
    /// The loop answers this request (which carries the token it was given).
    Later(Request),
}

/// Which server a pending reply goes out on.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) enum Route {
    /// `~/reset` (`None`) or vehicle `v`'s `/<name>/reset`.
    Reset(Option<usize>),
    Step,
    /// Parameter service `i` (answered at once: never pending).
    Param(usize),
    /// Simulation Interfaces service `i` of [`Entities::sim`].
    Sim(usize),
}

/// A request handed to the loop, waiting for its reply.
struct Pending {
    route: Route,
    to: ReplyTo,
}

/// The requests in flight and the warnings about failed ones.
#[derive(Default)]
pub(super) struct Calls {
    /// Every pending reply, by the token of its request.
    pending: HashMap<u64, Pending>,
    next_token: u64,
    warn_request: RateLimit,
    warn_reply: RateLimit,
    warn_unmatched: RateLimit,
}

impl Calls {
    /// Takes the requests waiting at `server` of `service` (up to the bound), decodes and
    /// handles each, answers those answered at once and hands the rest to the loop, replies
    /// pending on `route`. Says whether it stopped at the bound.
    pub fn serve<S: Service>(
        &mut self,
        service: &mut S,
        server: &DualServer,
        route: Route,
        link: &DdsEnd,
        r: &mut DdsReport,
    ) -> bool {
        let (mut errors, mut bad, mut failed) = (Vec::new(), Vec::new(), Vec::new());
        let bounded = drain(
            || server.receive().map_err(|e| e.to_string()),
            |req| {
                let (to, req) = match req.and_then(|q| Ok((q.reply_to, service.decode(q.cdr)?))) {
                    Ok(x) => x,
                    Err(err) => return errors.push(err),
                };
                r.requests += 1;
                match service.handle(req, self.next_token + 1) {
                    Ok(Handled::Later(req)) => {
                        self.next_token += 1;
                        self.pending.insert(self.next_token, Pending { route, to });
                        let _ = link.requests.send(req);
                    }
                    Ok(Handled::Now { reply, news }) => {
                        if let Some(news) = news {
                            let _ = link.requests.send(news);
                        }
                        if let Err(err) = send::<S>(server, &reply, to) {
                            failed.push(err);
                        }
                    }
                    Err(err) => bad.push(err),
                }
            },
        );
        for err in errors.into_iter().chain(bad) {
            self.request_failed(service.name(), err, r);
        }
        for err in failed {
            self.reply_failed(service.name(), err, r);
        }
        bounded
    }

    /// Sends each of the loop's `replies` to the client of its request (a reply with no
    /// pending request is dropped).
    pub fn answer(&mut self, e: &Entities, replies: Vec<Reply>, r: &mut DdsReport) {
        use super::families::{ResetService, StepService};
        use crate::ros::sim_interfaces::SimService;
        for reply in replies {
            let Some(Pending { route, to }) = self.pending.remove(&reply.token()) else {
                continue;
            };
            let sent = match route {
                Route::Reset(v) => answer::<ResetService>(e.reset_server(v), reply, to)
                    .map_err(|err| ("reset", err)),
                Route::Step => {
                    answer::<StepService>(&e.step, reply, to).map_err(|err| ("step", err))
                }
                Route::Param(_) => Ok(()),
                Route::Sim(i) => match e.sim.get(i) {
                    Some((service, server)) => {
                        answer::<SimService>(server, reply, to).map_err(|err| (service.name(), err))
                    }
                    None => Ok(()),
                },
            };
            if let Err((what, err)) = sent {
                self.reply_failed(what, err, r);
            }
        }
    }

    /// Writes the replies held for their clients' reply readers on every server of `e` (see
    /// [`DualServer::flush`]); counts and warns about those written unmatched.
    pub fn flush(&mut self, e: &Entities, r: &mut DdsReport) {
        let now = Instant::now();
        for (what, server) in e.servers() {
            // Also keeps the server's matched set current when it holds nothing.
            let (done, errors) = server.flush(now);
            r.replies_held += done.sent + done.unmatched;
            r.replies_unmatched += done.unmatched;
            if done.unmatched > 0 && self.warn_unmatched.ready() {
                log::warn!(
                    "~/{what}: a reply's client did not match its reply reader within {} s; \
                     written anyway, {} such replies so far",
                    MATCH_WAIT.as_secs(),
                    r.replies_unmatched
                );
            }
            for err in errors {
                self.reply_failed(what, err.to_string(), r);
            }
        }
    }

    /// Counts a request that failed to decode, warning at most once a second.
    fn request_failed(&mut self, what: &str, err: String, r: &mut DdsReport) {
        r.request_errors += 1;
        if self.warn_request.ready() {
            log::warn!(
                "~/{what} request failed to decode ({err}); {} so far",
                r.request_errors
            );
        }
    }

    /// Counts a reply that could not be sent, warning at most once a second.
    fn reply_failed(&mut self, what: &str, err: String, r: &mut DdsReport) {
        r.reply_errors += 1;
        if self.warn_reply.ready() {
            log::warn!(
                "~/{what} reply not sent ({err}); {} failed replies so far",
                r.reply_errors
            );
        }
    }
}

/// Sends the reply of family `S` in the loop's `reply` to `to` on `server`.
fn answer<S: Service>(server: &DualServer, reply: Reply, to: ReplyTo) -> Result<(), String> {
    match S::reply_of(reply) {
        Some(reply) => send::<S>(server, &reply, to),
        None => Ok(()),
    }
}

/// Encodes `reply` and sends it to `to` on `server`.
fn send<S: Service>(server: &DualServer, reply: &S::Reply, to: ReplyTo) -> Result<(), String> {
    let mut cdr = Vec::new();
    S::encode(reply, &mut cdr);
    server
        .reply(to, &cdr, Instant::now())
        .map_err(|e| e.to_string())
}
