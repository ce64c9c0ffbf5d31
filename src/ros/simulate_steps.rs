//! The Simulation Interfaces `SimulateSteps` action (`simulation_interfaces/action/
//! SimulateSteps`, the same in Jazzy's release 1.5.1 and in 2.x) as ROS 2 puts an action on
//! the wire: three services under `<action>/_action/` (`send_goal`, `get_result`,
//! `cancel_goal`) and two topics (`feedback`, `status`), with `action_msgs`' goal bookkeeping.
//! The mirrors of their messages, their Jazzy type hashes, and the goal state machine
//! ([`Goals`]): pure, driven by the DDS thread (`dds::node::action`), which steps the loop in
//! batches and answers the clients.

use serde::{Deserialize, Serialize};

use super::msgs::Time;
use super::schema::{srv, MsgType};
use super::sim_interfaces::{result, SimResult};

/// `unique_identifier_msgs/UUID`.
pub type Uuid = [u8; 16];

/// `action_msgs/msg/GoalStatus` values.
pub mod status {
    pub const UNKNOWN: i8 = 0;
    pub const ACCEPTED: i8 = 1;
    pub const EXECUTING: i8 = 2;
    pub const CANCELING: i8 = 3;
    pub const SUCCEEDED: i8 = 4;
    pub const CANCELED: i8 = 5;
    pub const ABORTED: i8 = 6;
}

/// `action_msgs/srv/CancelGoal` return codes.
pub mod cancel_code {
    pub const ERROR_NONE: i8 = 0;
    pub const ERROR_REJECTED: i8 = 1;
    pub const ERROR_UNKNOWN_GOAL_ID: i8 = 2;
    pub const ERROR_GOAL_TERMINATED: i8 = 3;
}

/// `action_msgs/msg/GoalInfo`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct GoalInfo {
    pub goal_id: Uuid,
    pub stamp: Time,
}

/// `SimulateSteps_SendGoal` request: the goal's id and `SimulateSteps_Goal` (`steps`).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct SendGoalRequest {
    pub goal_id: Uuid,
    pub steps: u64,
}

/// `SimulateSteps_SendGoal` response.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct SendGoalResponse {
    pub accepted: bool,
    pub stamp: Time,
}

/// `SimulateSteps_GetResult` request.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct GetResultRequest {
    pub goal_id: Uuid,
}

/// `SimulateSteps_GetResult` response: the goal's status and `SimulateSteps_Result`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct GetResultResponse {
    pub status: i8,
    pub result: SimResult,
}

/// `SimulateSteps_FeedbackMessage`: the goal's id and `SimulateSteps_Feedback`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct FeedbackMessage {
    pub goal_id: Uuid,
    pub completed_steps: u64,
    pub remaining_steps: u64,
}

/// `action_msgs/srv/CancelGoal` request.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct CancelRequest {
    pub goal_info: GoalInfo,
}

/// `action_msgs/srv/CancelGoal` response.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct CancelResponse {
    pub return_code: i8,
    pub goals_canceling: Vec<GoalInfo>,
}

/// `action_msgs/msg/GoalStatus`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct GoalStatus {
    pub goal_info: GoalInfo,
    pub status: i8,
}

/// `action_msgs/msg/GoalStatusArray`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct GoalStatusArray {
    pub status_list: Vec<GoalStatus>,
}

// Jazzy's hashes (rosidl's, in share/<pkg>/{action,srv,msg}/<Type>.json of the builds;
// tests/python/test_simulate_steps.py checks what the endpoints announce against them).
srv! {
    SEND_GOAL = "simulation_interfaces/action/SimulateSteps_SendGoal",
        "RIHS01_504407b9ff5617a737df8222cf581452b4f2e699e11e940d8d36590c5fb07d01",
        "RIHS01_275e6fd2fafc5d33dcdc83bdea6de5cf29f30b9df74a3b9514a8c5d501fd0fe3",
        "RIHS01_755f44a68d1e8d116f50dfed7ab30a140137fb71ad59eca4851d55abe2b3d4c2";
    GET_RESULT = "simulation_interfaces/action/SimulateSteps_GetResult",
        "RIHS01_a1dae0516ab5c70d6d797e1bcd55c9448dfbb1966643f1ebd3e3f153d8169ae0",
        "RIHS01_4591b0bfbcb881003bbd46a2acebcaddceb977e5352905218688ce5ed051fdeb",
        "RIHS01_5658172e771cb145a986a8ef4c2b80b5407b741038453b8539e35bed5ff23207";
    CANCEL_GOAL = "action_msgs/srv/CancelGoal",
        "RIHS01_573d8b0a534451d7bc2ac8c5ffde8ac14b8593b7001175d0cd6516dcbeb8689a",
        "RIHS01_3d3c84653c1f96918086887e1dcb236faec88b81a5b14fd4cf4840065bcdf8af",
        "RIHS01_35e682cf3f510e83c70a82a4aac888496dedee56773bf9d8e5e0aa81f9e1c960";
}

/// The feedback topic's type (published, not recorded: no schema text).
pub const FEEDBACK: MsgType = MsgType {
    name: "simulation_interfaces/action/SimulateSteps_FeedbackMessage",
    text: "",
    deps: &[],
    hash: "RIHS01_a30dee7ee7380769e616406ec5067b238aa2b27e1dbd7a5957fba1d908d7754d",
};

/// The status topic's type (published, not recorded: no schema text).
pub const STATUS: MsgType = MsgType {
    name: "action_msgs/msg/GoalStatusArray",
    text: "",
    deps: &[],
    hash: "RIHS01_6c1684b00f177d37438febe6e709fc4e2b0d4248dca4854946f9ed8b30cda83e",
};

/// The action's name under the node (`~/simulate_steps`).
pub const NAME: &str = "simulate_steps";

/// How many terminated goals keep their result for `get_result` (the oldest go first).
const KEEP_TERMINATED: usize = 16;

/// The most steps one batch asks of the loop: a cancel takes effect within this many ticks.
const MAX_BATCH: u64 = 1000;

/// A goal and how far it is.
#[derive(Clone, Debug, PartialEq)]
struct Goal {
    info: GoalInfo,
    steps: u64,
    completed: u64,
    status: i8,
    /// The batch the loop is stepping: (its token, its steps).
    batch: Option<(u64, u64)>,
    result: SimResult,
}

impl Goal {
    fn terminal(&self) -> bool {
        matches!(
            self.status,
            status::SUCCEEDED | status::CANCELED | status::ABORTED
        )
    }

    /// Steps per batch: about a hundred feedbacks per goal, one per step for goals of up to a
    /// hundred steps.
    fn batch_size(&self) -> u64 {
        self.steps.div_ceil(100).clamp(1, MAX_BATCH)
    }
}

/// What the DDS thread does after a change to the goals.
#[derive(Debug, Default, PartialEq)]
pub struct Effects {
    /// Ask the loop for a batch: (token, ticks), answered with that token.
    pub step: Option<(u64, u32)>,
    pub feedback: Option<FeedbackMessage>,
    /// The goals' statuses changed: publish [`Goals::status_array`].
    pub status: bool,
    /// A goal terminated: answer its `get_result` waiters with this.
    pub finished: Option<(Uuid, GetResultResponse)>,
}

/// The action's goals: one executes at a time (a goal sent while one is executing is
/// rejected); terminated goals keep their result for `get_result`.
#[derive(Debug)]
pub struct Goals {
    goals: Vec<Goal>,
    /// Tokens for the loop's step requests, from `first_token` up (the DDS thread's other
    /// requests use tokens below it).
    next_token: u64,
}

impl Goals {
    pub fn new(first_token: u64) -> Self {
        Goals {
            goals: Vec::new(),
            next_token: first_token,
        }
    }

    /// Whether the loop's reply with `token` is one of this action's batches.
    pub fn owns(&self, token: u64) -> bool {
        self.goals
            .iter()
            .any(|g| g.batch.is_some_and(|(t, _)| t == token))
    }

    /// A goal sent at `now`: accepted unless another executes (or its id is taken); its
    /// first batch goes to the loop, which fails it when the simulation is not paused.
    pub fn send(&mut self, req: &SendGoalRequest, now: Time) -> (SendGoalResponse, Effects) {
        let busy = self.goals.iter().any(|g| !g.terminal());
        let taken = self.goals.iter().any(|g| g.info.goal_id == req.goal_id);
        let mut fx = Effects::default();
        if busy || taken {
            let reply = SendGoalResponse {
                accepted: false,
                stamp: now,
            };
            return (reply, fx);
        }
        self.goals.push(Goal {
            info: GoalInfo {
                goal_id: req.goal_id,
                stamp: now,
            },
            steps: req.steps,
            completed: 0,
            status: status::EXECUTING,
            batch: None,
            result: SimResult::ok(),
        });
        fx.status = true;
        let last = self.goals.len() - 1;
        if req.steps == 0 {
            fx.finished = Some(self.finish(last, status::SUCCEEDED, SimResult::ok()));
        } else {
            fx.step = Some(self.next_batch(last));
        }
        self.forget_old();
        let reply = SendGoalResponse {
            accepted: true,
            stamp: now,
        };
        (reply, fx)
    }

    /// The loop stepped the batch of `token`: `success` false when the simulation was not
    /// paused. Feedback, then the next batch, or the goal's end.
    pub fn stepped(&mut self, token: u64, success: bool) -> Effects {
        let mut fx = Effects::default();
        let Some(i) = self
            .goals
            .iter()
            .position(|g| g.batch.is_some_and(|(t, _)| t == token))
        else {
            return fx;
        };
        let (_, n) = self.goals[i].batch.take().unwrap_or_default();
        let g = &mut self.goals[i];
        if !success {
            let why = if g.completed == 0 {
                "the simulation is not paused: pause it first (SetSimulationState PAUSED)".into()
            } else {
                format!(
                    "the simulation left the paused state after {} of {} steps",
                    g.completed, g.steps
                )
            };
            fx.status = true;
            let r = SimResult::err(result::OPERATION_FAILED, why);
            fx.finished = Some(self.finish(i, status::ABORTED, r));
            return fx;
        }
        g.completed += n;
        fx.feedback = Some(FeedbackMessage {
            goal_id: g.info.goal_id,
            completed_steps: g.completed,
            remaining_steps: g.steps - g.completed,
        });
        if g.status == status::CANCELING {
            let why = format!("canceled after {} of {} steps", g.completed, g.steps);
            fx.status = true;
            fx.finished = Some(self.finish(i, status::CANCELED, SimResult::err(result::OK, why)));
        } else if g.completed >= g.steps {
            fx.status = true;
            fx.finished = Some(self.finish(i, status::SUCCEEDED, SimResult::ok()));
        } else {
            fx.step = Some(self.next_batch(i));
        }
        fx
    }

    /// A cancel request, by `action_msgs/srv/CancelGoal`'s rules: a zero id and zero stamp
    /// cancel every goal; a zero id and a stamp, those accepted at or before it; an id, that
    /// goal (and, with a stamp, those at or before it). A goal being canceled stops at the end
    /// of its batch.
    pub fn cancel(&mut self, req: &CancelRequest) -> (CancelResponse, bool) {
        let GoalInfo { goal_id, stamp } = req.goal_info;
        let (any_id, any_stamp) = (goal_id == [0; 16], stamp == Time::default());
        let hit = |g: &Goal| {
            (!any_id && g.info.goal_id == goal_id)
                || (any_id && any_stamp)
                || (!any_stamp && g.info.stamp.nanos() <= stamp.nanos())
        };
        let mut reply = CancelResponse::default();
        let mut changed = false;
        let mut terminated = false;
        for g in self.goals.iter_mut().filter(|g| hit(g)) {
            if g.terminal() {
                terminated = true;
                continue;
            }
            if g.status != status::CANCELING {
                g.status = status::CANCELING;
                changed = true;
            }
            reply.goals_canceling.push(g.info);
        }
        let known = any_id || self.goals.iter().any(|g| g.info.goal_id == goal_id);
        reply.return_code = if !reply.goals_canceling.is_empty() {
            cancel_code::ERROR_NONE
        } else if !known {
            cancel_code::ERROR_UNKNOWN_GOAL_ID
        } else if terminated {
            cancel_code::ERROR_GOAL_TERMINATED
        } else {
            cancel_code::ERROR_REJECTED
        };
        (reply, changed)
    }

    /// The result of goal `id`: `None` while it runs (the reply waits for its end); an unknown
    /// goal gets `STATUS_UNKNOWN`, as rcl's servers answer.
    pub fn result(&self, id: &Uuid) -> Option<GetResultResponse> {
        match self.goals.iter().find(|g| &g.info.goal_id == id) {
            Some(g) if !g.terminal() => None,
            Some(g) => Some(GetResultResponse {
                status: g.status,
                result: g.result.clone(),
            }),
            None => Some(GetResultResponse {
                status: status::UNKNOWN,
                result: SimResult::err(result::NOT_FOUND, "no such goal"),
            }),
        }
    }

    /// Every goal kept, with its status, as the status topic carries them.
    pub fn status_array(&self) -> GoalStatusArray {
        GoalStatusArray {
            status_list: self
                .goals
                .iter()
                .map(|g| GoalStatus {
                    goal_info: g.info,
                    status: g.status,
                })
                .collect(),
        }
    }

    fn next_batch(&mut self, i: usize) -> (u64, u32) {
        let g = &mut self.goals[i];
        let n = g.batch_size().min(g.steps - g.completed);
        let token = self.next_token;
        self.next_token += 1;
        g.batch = Some((token, n));
        (token, n as u32)
    }

    fn finish(&mut self, i: usize, status: i8, r: SimResult) -> (Uuid, GetResultResponse) {
        let g = &mut self.goals[i];
        g.status = status;
        g.result = r;
        let reply = GetResultResponse {
            status,
            result: g.result.clone(),
        };
        (g.info.goal_id, reply)
    }

    /// Drops the oldest terminated goals past [`KEEP_TERMINATED`].
    fn forget_old(&mut self) {
        while self.goals.iter().filter(|g| g.terminal()).count() > KEEP_TERMINATED {
            if let Some(i) = self.goals.iter().position(Goal::terminal) {
                self.goals.remove(i);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ros::msgs::{from_cdr, to_cdr};

    fn t(sec: i32) -> Time {
        Time { sec, nanosec: 0 }
    }

    fn goal(id: u8, steps: u64) -> SendGoalRequest {
        SendGoalRequest {
            goal_id: [id; 16],
            steps,
        }
    }

    /// Runs goal `id` to its end, the loop answering every batch with `success`; returns the
    /// feedbacks seen and the end.
    fn run(g: &mut Goals, fx: Effects, success: bool) -> (Vec<FeedbackMessage>, Effects) {
        let mut fx = fx;
        let mut seen = Vec::new();
        while let Some((token, _)) = fx.step {
            assert!(g.owns(token));
            fx = g.stepped(token, success);
            seen.extend(fx.feedback.clone());
        }
        (seen, fx)
    }

    #[test]
    fn a_goal_steps_in_batches_with_feedback_and_succeeds_with_every_step_done() {
        let mut g = Goals::new(1 << 40);
        let (reply, fx) = g.send(&goal(1, 500), t(3));
        assert!(reply.accepted && fx.status);
        assert_eq!(g.result(&[1; 16]), None, "a running goal's result waits");
        let mut asked = 0;
        let mut fx = fx;
        let mut feedbacks = Vec::new();
        while let Some((token, n)) = fx.step {
            asked += n as u64;
            fx = g.stepped(token, true);
            feedbacks.extend(fx.feedback.clone());
        }
        assert_eq!(asked, 500, "exactly the steps asked for");
        assert_eq!(feedbacks.len(), 100);
        assert!(feedbacks
            .iter()
            .all(|f| f.completed_steps + f.remaining_steps == 500));
        assert_eq!(feedbacks.last().unwrap().remaining_steps, 0);
        let (id, end) = fx.finished.expect("finished");
        assert_eq!(
            (id, end.status, end.result.result),
            ([1; 16], status::SUCCEEDED, result::OK)
        );
        assert_eq!(g.result(&[1; 16]), Some(end));
        // One step a batch for short goals.
        let (_, fx) = g.send(&goal(2, 3), t(4));
        let (seen, _) = run(&mut g, fx, true);
        assert_eq!(
            seen.iter().map(|f| f.completed_steps).collect::<Vec<_>>(),
            [1, 2, 3]
        );
    }

    #[test]
    fn one_goal_at_a_time_and_a_goal_when_not_paused_is_aborted() {
        let mut g = Goals::new(0);
        let (_, fx) = g.send(&goal(1, 10), t(1));
        let (busy, _) = g.send(&goal(2, 10), t(1));
        assert!(!busy.accepted, "a second goal while one executes");
        let (seen, end) = run(&mut g, fx, false);
        assert!(seen.is_empty());
        let (_, r) = end.finished.unwrap();
        assert_eq!(
            (r.status, r.result.result),
            (status::ABORTED, result::OPERATION_FAILED)
        );
        assert!(r.result.error_message.contains("not paused"), "{r:?}");
        let (again, _) = g.send(&goal(1, 10), t(2));
        assert!(!again.accepted, "a goal id is used once");
        assert!(g.send(&goal(3, 10), t(2)).0.accepted);
    }

    #[test]
    fn a_cancel_stops_the_goal_at_the_end_of_its_batch() {
        let mut g = Goals::new(0);
        let (_, fx) = g.send(&goal(7, 1000), t(5));
        let (token, n) = fx.step.unwrap();
        assert_eq!(n, 10);
        let fx = g.stepped(token, true);
        let req = |id, sec| CancelRequest {
            goal_info: GoalInfo {
                goal_id: id,
                stamp: t(sec),
            },
        };
        let (unknown, _) = g.cancel(&req([9; 16], 0));
        assert_eq!(unknown.return_code, cancel_code::ERROR_UNKNOWN_GOAL_ID);
        let (reply, changed) = g.cancel(&req([7; 16], 0));
        assert!(changed);
        assert_eq!(reply.return_code, cancel_code::ERROR_NONE);
        assert_eq!(reply.goals_canceling[0].goal_id, [7; 16]);
        assert_eq!(g.status_array().status_list[0].status, status::CANCELING);
        let (token, _) = fx.step.unwrap();
        let end = g.stepped(token, true);
        assert!(end.step.is_none());
        assert_eq!(end.feedback.unwrap().completed_steps, 20);
        let (_, r) = end.finished.unwrap();
        assert_eq!(r.status, status::CANCELED);
        let (late, _) = g.cancel(&req([7; 16], 0));
        assert_eq!(late.return_code, cancel_code::ERROR_GOAL_TERMINATED);
        // Zero id and zero stamp: every goal; zero id and a stamp: those up to it.
        let (_, _) = g.send(&goal(8, 100), t(10));
        assert_eq!(g.cancel(&req([0; 16], 9)).0.goals_canceling.len(), 0);
        assert_eq!(g.cancel(&req([0; 16], 10)).0.goals_canceling.len(), 1);
        assert_eq!(g.cancel(&req([0; 16], 0)).0.goals_canceling.len(), 1);
    }

    #[test]
    fn unknown_goals_and_old_results() {
        let mut g = Goals::new(0);
        assert_eq!(g.result(&[5; 16]).unwrap().status, status::UNKNOWN);
        for id in 0..20u8 {
            let (_, fx) = g.send(&goal(id, 0), t(id as i32));
            assert!(fx.finished.is_some(), "zero steps succeed at once");
        }
        assert_eq!(g.status_array().status_list.len(), KEEP_TERMINATED);
        assert_eq!(g.result(&[0; 16]).unwrap().status, status::UNKNOWN);
        assert_eq!(g.result(&[19; 16]).unwrap().status, status::SUCCEEDED);
    }

    #[test]
    fn the_messages_have_rosidls_wire_layout() {
        // SendGoal_Request: uuid[16] then uint64 (aligned at 16): 24 bytes of body.
        let mut b = Vec::new();
        to_cdr(&goal(3, 500), &mut b);
        assert_eq!(b.len(), 4 + 24);
        assert_eq!(&b[4 + 16..], &500u64.to_le_bytes());
        assert_eq!(from_cdr::<SendGoalRequest>(&b).unwrap(), goal(3, 500));
        // GoalStatusArray: a sequence of {uuid, Time, int8}.
        let mut a = GoalStatusArray::default();
        a.status_list.push(GoalStatus {
            goal_info: GoalInfo {
                goal_id: [1; 16],
                stamp: t(2),
            },
            status: status::EXECUTING,
        });
        to_cdr(&a, &mut b);
        assert_eq!(b.len(), 4 + 4 + 16 + 8 + 1);
        assert_eq!(from_cdr::<GoalStatusArray>(&b).unwrap(), a);
    }
}
