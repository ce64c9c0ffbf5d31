//! The ROS 2 Simulation Interfaces on the loop thread, between two ticks: entity queries
//! answered from the engine as the input events already due will leave it, teleports, resets,
//! spawns and deletions checked here and answered with the input event the next tick applies
//! (the session queues it), and the simulation state (playing, paused, stopped) that the
//! drivers keep. Pure: no clock, no I/O.

use crate::config::{is_ros_token, Config, COINCIDE, MAX_FLEET};
use crate::convert::{pose_of, WORLD_FRAME};
use crate::dynamics::RigidBody;
use crate::engine::{Engine, EntityPatch, EntityView, Input, Inputs, PatchError};
use crate::ros::msgs::{Twist, Vector3};
use crate::ros::sim_interfaces::{
    passes, result, scope, state, EntityFilters, EntityState, SetEntityStateRequest, SimRequest,
    SimResponse, SimResult, SpawnEntityRequest,
};

/// What the driver does with a request the session does not answer itself.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Control {
    /// Advance `ticks` ticks if paused; `standard`: a `StepSimulation` (else `~/step`).
    Step {
        token: u64,
        ticks: u64,
        standard: bool,
    },
    GetState {
        token: u64,
    },
    SetState {
        token: u64,
        state: u8,
    },
}

/// Whether time runs.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum RunState {
    Playing,
    Paused,
    /// Paused after a reset (`SetSimulationState` `STATE_STOPPED`).
    Stopped,
}

impl RunState {
    pub fn wire(self) -> u8 {
        match self {
            RunState::Playing => state::PLAYING,
            RunState::Paused => state::PAUSED,
            RunState::Stopped => state::STOPPED,
        }
    }

    /// The state after asking for `target` (`reset`: the vehicles go back to their initial
    /// state first), and the result to answer; an unchanged state on refusal.
    pub fn set(self, target: u8) -> (RunState, bool, SimResult) {
        let next = match target {
            state::PLAYING => RunState::Playing,
            state::PAUSED => RunState::Paused,
            state::STOPPED => RunState::Stopped,
            3 => {
                return (
                    self,
                    false,
                    SimResult::err(
                        result::FEATURE_UNSUPPORTED,
                        "quadsim quits on SIGINT or SIGTERM (the recording is finalized then)",
                    ),
                )
            }
            _ => {
                return (
                    self,
                    false,
                    SimResult::err(
                        result::FEATURE_UNSUPPORTED,
                        format!("state {target}: quadsim has one world, always loaded"),
                    ),
                )
            }
        };
        if next == self {
            let why = format!("already {}", next.name());
            return (
                self,
                false,
                SimResult::err(result::ALREADY_IN_TARGET_STATE, why),
            );
        }
        (next, next == RunState::Stopped, SimResult::ok())
    }

    fn name(self) -> &'static str {
        match self {
            RunState::Playing => "playing",
            RunState::Paused => "paused",
            RunState::Stopped => "stopped",
        }
    }
}

/// The Simulation Interfaces view of one vehicle: its entity name and size.
#[derive(Clone, Debug)]
pub struct Entity {
    pub name: String,
    /// The radius of the sphere that bounds filters test against [m] (the arm length).
    pub radius: f64,
}

/// The entity name of the one vehicle of node `fq` (`/quad/quadsim`): its namespace's last
/// part (`quad`), or the node's name at the root.
pub fn entity_name(fq: &str) -> String {
    let (ns, name) = fq.rsplit_once('/').unwrap_or(("", fq));
    ns.rsplit('/')
        .find(|s| !s.is_empty())
        .unwrap_or(name)
        .to_string()
}

fn state_msg(v: &EntityView) -> EntityState {
    let mut s = EntityState::default();
    s.header.stamp = v.stamp.into();
    s.header.frame_id = WORLD_FRAME.into();
    s.pose = pose_of(&v.body);
    s.twist = Twist {
        linear: Vector3::from(&v.body.v),
        angular: Vector3::from(&v.angular_velocity),
    };
    s.acceleration = Twist {
        linear: Vector3::from(&v.linear_acceleration),
        angular: Vector3::from(&v.angular_acceleration),
    };
    s
}

/// What a request asks of the session now (the reply, and the input event to queue for the
/// next tick), or of the driver.
pub enum Answer {
    Now {
        resp: Box<SimResponse>,
        input: Option<Input>,
    },
    Driver(Control),
    /// Spawn this vehicle (checked: its name is new and valid, its pose sound).
    Spawn {
        name: String,
        initial: RigidBody,
    },
    /// Delete vehicle `v`.
    Delete(usize),
}

/// The vehicles as they will be once the events of `pending` apply: what a request between two
/// ticks sees.
struct World<'a> {
    engine: &'a Engine,
    pending: &'a Inputs,
    /// Index = vehicle (spawns queued in `pending` included).
    entities: &'a [Entity],
}

impl World<'_> {
    fn entity(&self, v: usize) -> Option<EntityView> {
        self.engine.entity_after(v, self.pending)
    }
}

/// Answers `req` (token `token`) against the engine's vehicles `entities` (index = vehicle),
/// with the events of `pending` already due at the next tick.
pub fn answer(
    engine: &Engine,
    pending: &Inputs,
    entities: &[Entity],
    token: u64,
    req: SimRequest,
) -> Answer {
    let world = World {
        engine,
        pending,
        entities,
    };
    let now = |resp| Answer::Now {
        resp: Box::new(resp),
        input: None,
    };
    match req {
        SimRequest::Features => now(SimResponse::features()),
        SimRequest::Reset { scope: s } => {
            if s == 0 || s & scope::STATE != 0 {
                let mut r = SimResult::ok();
                if s == 0 || s & scope::TIME != 0 {
                    r.error_message = "the state was reset; the time never is (it stays \
                                       monotonic: SCOPE_TIME is unsupported)"
                        .into();
                }
                Answer::Now {
                    resp: Box::new(SimResponse::Result(r)),
                    input: Some(Input::Reset(None)),
                }
            } else {
                now(SimResponse::Result(SimResult::err(
                    result::FEATURE_UNSUPPORTED,
                    format!(
                        "scope {s}: quadsim resets the state (SCOPE_STATE); the time stays \
                         monotonic and nothing is ever spawned"
                    ),
                )))
            }
        }
        SimRequest::Step { steps } => Answer::Driver(Control::Step {
            token,
            ticks: steps,
            standard: true,
        }),
        SimRequest::GetState => Answer::Driver(Control::GetState { token }),
        SimRequest::SetState { state } => Answer::Driver(Control::SetState { token, state }),
        SimRequest::Entities { filters, states } => {
            now(entities_matching(&world, &filters, states))
        }
        SimRequest::GetEntity { entity } => now(match find(&world, &entity) {
            Ok(i) => SimResponse::Entity {
                result: SimResult::ok(),
                state: world.entity(i).map(|v| state_msg(&v)).unwrap_or_default(),
            },
            Err(result) => SimResponse::Entity {
                result,
                state: EntityState::default(),
            },
        }),
        SimRequest::SetEntity(req) => {
            let (result, input) = set_entity(&world, &req);
            Answer::Now {
                resp: Box::new(SimResponse::Result(result)),
                input,
            }
        }
        SimRequest::Spawn(req) => match spawn_spec(&world, &req) {
            Ok((name, initial)) => Answer::Spawn { name, initial },
            Err(result) => now(SimResponse::Spawned {
                result,
                entity_name: String::new(),
            }),
        },
        SimRequest::Delete { entity } => match find(&world, &entity) {
            Ok(v) => Answer::Delete(v),
            Err(r) => now(SimResponse::Result(r)),
        },
    }
}

/// The index of the (not deleted) vehicle named `name`.
fn find(world: &World<'_>, name: &str) -> Result<usize, SimResult> {
    let entities = world.entities;
    let live = |i: &usize| world.entity(*i).is_some();
    (0..entities.len())
        .filter(live)
        .find(|&i| entities[i].name == name)
        .ok_or_else(|| {
            let known: Vec<&str> = (0..entities.len())
                .filter(live)
                .map(|i| entities[i].name.as_str())
                .collect();
            SimResult::err(
                result::NOT_FOUND,
                format!("no entity {name:?} (entities: {})", known.join(", ")),
            )
        })
}

/// The vehicle a `SpawnEntity` request asks for, or why not: a ROS name token never used in
/// this session (with `allow_renaming`, the first free `<name>_<n>`, or `quad<n>` for an
/// empty name), a namespace that is empty or the name, a pose in `world` with a rotation for
/// orientation, not below the ground and not where another vehicle is. The resource is not
/// read: every vehicle is the configured airframe.
fn spawn_spec(
    world: &World<'_>,
    req: &SpawnEntityRequest,
) -> Result<(String, RigidBody), SimResult> {
    let entities = world.entities;
    let config: &Config = &world.engine.spec().config;
    let fail = |code, why: String| Err(SimResult::err(code, why));
    if entities.len() >= MAX_FLEET {
        return fail(
            result::OPERATION_FAILED,
            format!("the fleet has {MAX_FLEET} vehicles, the most one node flies"),
        );
    }
    let taken = |n: &str| entities.iter().any(|e| e.name == n);
    let name = match req.name.as_str() {
        "" if !req.allow_renaming => {
            return fail(
                result::NAME_INVALID,
                "an empty name needs allow_renaming".into(),
            )
        }
        n if !n.is_empty() && !is_ros_token(n) => {
            return fail(
                result::NAME_INVALID,
                format!(
                    "{n:?} is not a ROS name (letters, digits and _, not starting with a digit,                      no __)"
                ),
            )
        }
        n if !taken(n) && !n.is_empty() => n.to_string(),
        n if !req.allow_renaming => {
            return fail(
                result::NAME_NOT_UNIQUE,
                format!("{n:?} is taken (names are never reused in a session)"),
            )
        }
        "" => (entities.len()..)
            .map(|i| format!("quad{i}"))
            .find(|n| !taken(n))
            .unwrap_or_default(),
        n => (1..)
            .map(|i| format!("{n}_{i}"))
            .find(|n| !taken(n))
            .unwrap_or_default(),
    };
    if !req.entity_namespace.is_empty() && req.entity_namespace.trim_matches('/') != name {
        return fail(
            result::NAMESPACE_INVALID,
            format!(
                "a vehicle's topics are under its name ({name:?}); entity_namespace must be                  empty or that (got {:?})",
                req.entity_namespace
            ),
        );
    }
    let pose = &req.initial_pose;
    let frame = &pose.header.frame_id;
    if !frame.is_empty() && frame != WORLD_FRAME {
        return fail(
            result::SPAWN_INVALID_POSE,
            format!("frame {frame:?}: vehicles spawn in {WORLD_FRAME:?} (or an empty frame)"),
        );
    }
    let p = nalgebra::Vector3::from(&pose.pose.position);
    let o = &pose.pose.orientation;
    let q = nalgebra::Quaternion::new(o.w, o.x, o.y, o.z);
    let norm = q.norm();
    let rotation = (norm - 1.0).abs() <= 1e-3;
    if !p.iter().all(|x| x.is_finite()) || !rotation {
        return fail(
            result::SPAWN_INVALID_POSE,
            format!(
                "the position must be finite and the orientation a rotation (quaternion norm                  {norm})"
            ),
        );
    }
    if config.ground.enabled && p.z < 0.0 {
        return fail(
            result::SPAWN_INVALID_POSE,
            format!("the position is below the ground (z = {} m < 0)", p.z),
        );
    }
    let near = (0..entities.len())
        .filter_map(|i| Some((i, world.entity(i)?)))
        .find(|(_, v)| (v.body.p - p).norm() < COINCIDE);
    if let Some((i, _)) = near {
        return fail(
            result::SPAWN_INVALID_POSE,
            format!("{} is at that point", entities[i].name),
        );
    }
    let initial = RigidBody {
        q: q.normalize(),
        ..RigidBody::at_rest(p)
    };
    Ok((name, initial))
}

fn entities_matching(world: &World<'_>, filters: &EntityFilters, with_states: bool) -> SimResponse {
    let mut names = Vec::new();
    let mut states = Vec::new();
    for (i, e) in world.entities.iter().enumerate() {
        let Some(view) = world.entity(i) else {
            continue; // deleted
        };
        match passes(filters, &e.name, &view.body.p, e.radius) {
            Ok(true) => {
                names.push(e.name.clone());
                states.push(state_msg(&view));
            }
            Ok(false) => {}
            Err(result) => {
                return SimResponse::Entities {
                    result,
                    entities: Vec::new(),
                    states: with_states.then(Vec::new),
                }
            }
        }
    }
    SimResponse::Entities {
        result: SimResult::ok(),
        entities: names,
        states: with_states.then_some(states),
    }
}

/// The teleport `req` asks for, checked: its result, and the input event to queue.
fn set_entity(world: &World<'_>, req: &SetEntityStateRequest) -> (SimResult, Option<Input>) {
    let i = match find(world, &req.entity) {
        Ok(i) => i,
        Err(r) => return (r, None),
    };
    let frame = &req.state.header.frame_id;
    if !frame.is_empty() && frame != WORLD_FRAME {
        let why = format!("frame {frame:?}: states are set in {WORLD_FRAME:?} (or an empty frame)");
        return (SimResult::err(result::OPERATION_FAILED, why), None);
    }
    let s = &req.state;
    let v = nalgebra::Vector3::from;
    let o = &s.pose.orientation;
    let mut patch = EntityPatch::default();
    if req.set_pose {
        patch.position = Some(v(&s.pose.position));
        patch.orientation = Some(nalgebra::Quaternion::new(o.w, o.x, o.y, o.z));
    }
    if req.set_twist {
        patch.velocity = Some(v(&s.twist.linear));
        patch.angular_velocity = Some(v(&s.twist.angular));
    }
    let ground = world.engine.spec().config.ground.enabled;
    match patch.checked(ground) {
        Ok(patch) => {
            let r = match req.set_acceleration {
                true => SimResult {
                    result: result::OK,
                    error_message: "the acceleration is ignored (it follows from the motors)"
                        .into(),
                },
                false => SimResult::ok(),
            };
            (r, Some(Input::SetEntity { vehicle: i, patch }))
        }
        Err(e @ PatchError::NonFinite("velocity" | "angular velocity")) => (
            SimResult::err(result::OPERATION_FAILED, e.to_string()),
            None,
        ),
        Err(e) => (SimResult::err(result::INVALID_POSE, e.to_string()), None),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn entity_names_come_from_the_namespace() {
        assert_eq!(entity_name("/quad/quadsim"), "quad");
        assert_eq!(entity_name("/a/b/quadsim"), "b");
        assert_eq!(entity_name("/quadsim"), "quadsim");
    }

    #[test]
    fn simulation_state_transitions() {
        use RunState::*;
        assert_eq!(Playing.set(state::PAUSED), (Paused, false, SimResult::ok()));
        assert_eq!(
            Paused.set(state::PLAYING),
            (Playing, false, SimResult::ok())
        );
        assert_eq!(
            Playing.set(state::STOPPED),
            (Stopped, true, SimResult::ok())
        );
        assert_eq!(Stopped.set(state::PAUSED), (Paused, false, SimResult::ok()));
        let (s, reset, r) = Paused.set(state::PAUSED);
        assert_eq!(
            (s, reset, r.result),
            (Paused, false, result::ALREADY_IN_TARGET_STATE)
        );
        for target in [3, 4, 5, 200] {
            let (s, reset, r) = Playing.set(target);
            assert_eq!(
                (s, reset, r.result),
                (Playing, false, result::FEATURE_UNSUPPORTED)
            );
        }
    }
}
