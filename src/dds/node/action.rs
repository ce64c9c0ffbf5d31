//! `~/simulate_steps`, the Simulation Interfaces `SimulateSteps` action, on the wire: its
//! three services (each a [`DualServer`]: both rmw request forms, replies that wait for their
//! client's reply reader), its feedback and status writers, and the goals
//! ([`crate::ros::simulate_steps::Goals`]), whose batches the loop steps as `~/step` requests
//! (with tokens of their own) and whose `get_result` replies wait for the goal's end.

use std::collections::HashMap;
use std::time::{Instant, SystemTime, UNIX_EPOCH};

use ros2_client::Publisher;

use crate::dds::link::{DdsEnd, Reply, Request};
use crate::dds::raw::RawCdr;
use crate::dds::service::{DualServer, ReplyTo};
use crate::ros::msgs::{from_cdr, to_cdr, Time};
use crate::ros::simulate_steps::{
    CancelRequest, Effects, GetResultRequest, GetResultResponse, Goals, SendGoalRequest, Uuid,
};

use super::drain::{drain, RateLimit};
use super::report::DdsReport;

/// The loop's tokens for the action's batches start here (those of [`super::calls::Calls`]
/// count up from 1).
const FIRST_TOKEN: u64 = 1 << 62;

/// The action's endpoints and goals.
pub(super) struct StepsAction {
    pub send_goal: DualServer,
    pub get_result: DualServer,
    pub cancel_goal: DualServer,
    pub feedback: Publisher<RawCdr>,
    pub status: Publisher<RawCdr>,
    goals: Goals,
    /// `get_result` requests waiting for their goal's end.
    waiting: HashMap<Uuid, Vec<ReplyTo>>,
    warn: RateLimit,
}

/// Which of the action's services a request came in on.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) enum ActionService {
    SendGoal,
    GetResult,
    CancelGoal,
}

impl ActionService {
    pub const ALL: [ActionService; 3] = [
        ActionService::SendGoal,
        ActionService::GetResult,
        ActionService::CancelGoal,
    ];

    /// The service's name under the action (`<action>/_action/<name>`).
    pub fn name(self) -> &'static str {
        match self {
            ActionService::SendGoal => "send_goal",
            ActionService::GetResult => "get_result",
            ActionService::CancelGoal => "cancel_goal",
        }
    }
}

/// The wall clock as `builtin_interfaces/Time` (goal stamps).
fn now() -> Time {
    let d = SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .unwrap_or_default();
    Time {
        sec: d.as_secs() as i32,
        nanosec: d.subsec_nanos(),
    }
}

fn cdr<T: serde::Serialize>(m: &T) -> Vec<u8> {
    let mut b = Vec::new();
    to_cdr(m, &mut b);
    b
}

impl StepsAction {
    pub fn new(
        [send_goal, get_result, cancel_goal]: [DualServer; 3],
        feedback: Publisher<RawCdr>,
        status: Publisher<RawCdr>,
    ) -> Self {
        StepsAction {
            send_goal,
            get_result,
            cancel_goal,
            feedback,
            status,
            goals: Goals::new(FIRST_TOKEN),
            waiting: HashMap::new(),
            warn: RateLimit::default(),
        }
    }

    pub fn server(&self, s: ActionService) -> &DualServer {
        match s {
            ActionService::SendGoal => &self.send_goal,
            ActionService::GetResult => &self.get_result,
            ActionService::CancelGoal => &self.cancel_goal,
        }
    }

    /// Takes the loop's replies to the action's batches out of `replies` and goes on with
    /// their goals.
    pub fn take_replies(&mut self, replies: &mut Vec<Reply>, link: &DdsEnd, r: &mut DdsReport) {
        let mut i = 0;
        while i < replies.len() {
            if let Reply::Step { token, success, .. } = replies[i] {
                if self.goals.owns(token) {
                    replies.remove(i);
                    let fx = self.goals.stepped(token, success);
                    self.apply(fx, link, r);
                    continue;
                }
            }
            i += 1;
        }
    }

    /// Serves the requests waiting at service `s` (up to the bound); says whether it stopped
    /// at the bound.
    pub fn serve(&mut self, s: ActionService, link: &DdsEnd, r: &mut DdsReport) -> bool {
        let mut requests = Vec::new();
        let bounded = drain(
            || self.server(s).receive().map_err(|e| e.to_string()),
            |req| requests.push(req),
        );
        for req in requests {
            let req = match req {
                Ok(req) => req,
                Err(err) => {
                    self.failed(s, err, r);
                    continue;
                }
            };
            r.requests += 1;
            if let Err(err) = self.handle(s, req.reply_to, &req.cdr, link, r) {
                self.failed(s, err, r);
            }
        }
        bounded
    }

    fn handle(
        &mut self,
        s: ActionService,
        to: ReplyTo,
        req: &[u8],
        link: &DdsEnd,
        r: &mut DdsReport,
    ) -> Result<(), String> {
        let at = Instant::now();
        let err = |e: crate::ros::msgs::DecodeError| e.to_string();
        match s {
            ActionService::SendGoal => {
                let goal = from_cdr::<SendGoalRequest>(req).map_err(err)?;
                let (reply, fx) = self.goals.send(&goal, now());
                if reply.accepted {
                    log::info!("~/simulate_steps: goal of {} steps accepted", goal.steps);
                }
                self.reply(s, to, &cdr(&reply), at, r);
                self.apply(fx, link, r);
            }
            ActionService::GetResult => {
                let q = from_cdr::<GetResultRequest>(req).map_err(err)?;
                match self.goals.result(&q.goal_id) {
                    Some(res) => self.reply(s, to, &cdr(&res), at, r),
                    None => self.waiting.entry(q.goal_id).or_default().push(to),
                }
            }
            ActionService::CancelGoal => {
                let q = from_cdr::<CancelRequest>(req).map_err(err)?;
                let (reply, changed) = self.goals.cancel(&q);
                self.reply(s, to, &cdr(&reply), at, r);
                if changed {
                    self.publish_status(r);
                }
            }
        }
        Ok(())
    }

    /// Does what a change to the goals asks: the next batch to the loop, feedback, status,
    /// and the result to the goal's waiting clients.
    fn apply(&mut self, fx: Effects, link: &DdsEnd, r: &mut DdsReport) {
        if let Some((token, ticks)) = fx.step {
            let _ = link.requests.send(Request::Step { token, ticks });
        }
        if let Some(f) = fx.feedback {
            let ok = self.feedback.publish(RawCdr::of(&cdr(&f))).is_ok();
            r.count(ok);
        }
        if fx.status {
            self.publish_status(r);
        }
        if let Some((id, res)) = fx.finished {
            self.finished(id, &res, r);
        }
    }

    fn finished(&mut self, id: Uuid, res: &GetResultResponse, r: &mut DdsReport) {
        log::info!(
            "~/simulate_steps: goal ended with status {} ({})",
            res.status,
            res.result.error_message
        );
        let at = Instant::now();
        for to in self.waiting.remove(&id).unwrap_or_default() {
            self.reply(ActionService::GetResult, to, &cdr(res), at, r);
        }
    }

    fn publish_status(&self, r: &mut DdsReport) {
        let ok = self
            .status
            .publish(RawCdr::of(&cdr(&self.goals.status_array())))
            .is_ok();
        r.count(ok);
    }

    fn reply(&self, s: ActionService, to: ReplyTo, cdr: &[u8], at: Instant, r: &mut DdsReport) {
        if let Err(err) = self.server(s).reply(to, cdr, at) {
            r.reply_errors += 1;
            log::warn!(
                "~/simulate_steps/_action/{}: reply not sent ({err})",
                s.name()
            );
        }
    }

    fn failed(&mut self, s: ActionService, err: String, r: &mut DdsReport) {
        r.request_errors += 1;
        if !self.warn.ready() {
            return;
        }
        log::warn!(
            "~/simulate_steps/_action/{} request failed ({err}); {} so far",
            s.name(),
            r.request_errors
        );
    }
}
