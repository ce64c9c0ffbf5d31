//! ROS 2 Simulation Interfaces (`simulation_interfaces`: the simulator-agnostic standard that
//! Gazebo, Isaac Sim and O3DE serve): the mirrors of the services quadsim serves under `~/`
//! (`/quad/quadsim/get_simulator_features`, ...), their type hashes, what quadsim says it
//! supports, and the entity filters.
//!
//! Two releases are in use: 1.5.1, the one ROS 2 Jazzy ships, and 2.x (2.1.0). Of the services
//! served here only two differ between them, and both releases' requests are read:
//! - `SetEntityState`: 2.x adds the `set_pose`, `set_twist`, `set_acceleration` flags after the
//!   state; a 1.5.1 request (no flags) sets pose and twist both.
//! - `SpawnEntity`: 1.5.1's `string uri, string resource_string` are 2.x's
//!   `Resource entity_resource`, the same two strings: the same CDR.
//!
//! The responses, the nested messages (`EntityState`, `EntityFilters`, `Bounds`, `Result`,
//! `SimulatorFeatures` and its constants) and the other nine services are the same in both. An
//! endpoint announces one type hash: these are Jazzy's 1.5.1 (endpoints match by type name, so
//! a 2.x client of those two services is answered all the same, as
//! tests/python/test_sim_interfaces.py shows).

use serde::{Deserialize, Serialize};

use super::msgs::{from_cdr, to_cdr, DecodeError, Header, Pose, Twist, Vector3};
use super::schema::{srv, SrvType};

/// `simulation_interfaces/msg/Result` codes, and the services' own (above 100).
pub mod result {
    pub const FEATURE_UNSUPPORTED: u8 = 0;
    pub const OK: u8 = 1;
    pub const NOT_FOUND: u8 = 2;
    pub const INCORRECT_STATE: u8 = 3;
    pub const OPERATION_FAILED: u8 = 4;
    /// `SetSimulationState`.
    pub const ALREADY_IN_TARGET_STATE: u8 = 101;
    pub const INCORRECT_TRANSITION: u8 = 103;
    /// `SetEntityState`.
    pub const INVALID_POSE: u8 = 101;
    /// `SpawnEntity`.
    pub const NAME_NOT_UNIQUE: u8 = 101;
    pub const NAME_INVALID: u8 = 102;
    pub const NAMESPACE_INVALID: u8 = 105;
    pub const SPAWN_INVALID_POSE: u8 = 109;
}

/// `simulation_interfaces/msg/SimulationState` values.
pub mod state {
    pub const STOPPED: u8 = 0;
    pub const PLAYING: u8 = 1;
    pub const PAUSED: u8 = 2;
}

/// `simulation_interfaces/srv/ResetSimulation` scope bits (0 means all of them).
pub mod scope {
    pub const TIME: u8 = 1;
    pub const STATE: u8 = 2;
}

/// `EntityCategory.CATEGORY_ROBOT`: what a vehicle is.
pub const CATEGORY_ROBOT: u8 = 1;
/// `Bounds` types.
const BOUNDS_EMPTY: u8 = 0;
const BOUNDS_BOX: u8 = 1;
const BOUNDS_SPHERE: u8 = 3;

/// The `SimulatorFeatures` quadsim supports, and only those: spawning and deleting vehicles
/// (0, 1); entity filtering by box (and sphere, which every simulator must) and by category (6,
/// 8); entity state get and set (10, 11); reset, of the state only (20, 22: the time stays
/// monotonic, for /clock and the recording; spawned vehicles stay, reset to where they were
/// spawned); simulation state get, set and pause (24, 25, 26); single and multiple steps
/// through `StepSimulation` (31, 32) and the `SimulateSteps` action (33, `~/simulate_steps`:
/// [`super::simulate_steps`]).
pub const FEATURES: [u16; 14] = [0, 1, 6, 8, 10, 11, 20, 22, 24, 25, 26, 31, 32, 33];

/// What `GetSimulatorFeatures` says besides the list.
pub const CUSTOM_INFO: &str = "quadsim: quadcopters at 1 kHz. Entities are the vehicles, \
category ROBOT, no tags. SpawnEntity starts a vehicle of the configured airframe (any resource \
is accepted and not read) at initial_pose (world frame), at rest, its topics under \
<node namespace>/<name>; DeleteEntity removes one. ResetSimulation resets the state, never the time (SCOPE_TIME alone is \
unsupported). SetSimulationState: PLAYING, PAUSED (the clock and the vehicle hold, also in \
realtime), STOPPED (reset and paused). StepSimulation and the SimulateSteps action (~/simulate_steps: feedback per batch, cancel honoured) step when paused. SetEntityState: pose \
and twist in the world frame, applied at the next tick boundary and recorded; acceleration is \
ignored.";

/// `simulation_interfaces/msg/Result`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct SimResult {
    pub result: u8,
    pub error_message: String,
}

impl SimResult {
    pub fn ok() -> Self {
        SimResult {
            result: result::OK,
            error_message: String::new(),
        }
    }

    pub fn err(code: u8, why: impl Into<String>) -> Self {
        SimResult {
            result: code,
            error_message: why.into(),
        }
    }
}

/// `simulation_interfaces/msg/SimulatorFeatures`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct SimulatorFeatures {
    pub features: Vec<u16>,
    pub spawn_formats: Vec<String>,
    pub custom_info: String,
}

/// `simulation_interfaces/msg/TagsFilter`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct TagsFilter {
    pub tags: Vec<String>,
    pub filter_mode: u8,
}

/// `simulation_interfaces/msg/Bounds`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Bounds {
    pub kind: u8,
    pub points: Vec<Vector3>,
}

/// `simulation_interfaces/msg/EntityFilters` (`categories`: `EntityCategory` is one `uint8`).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct EntityFilters {
    pub filter: String,
    pub categories: Vec<u8>,
    pub tags: TagsFilter,
    pub bounds: Bounds,
}

/// `simulation_interfaces/msg/EntityState` (`acceleration` is a `geometry_msgs/Accel`, laid out
/// as a `Twist`).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct EntityState {
    pub header: Header,
    pub pose: Pose,
    pub twist: Twist,
    pub acceleration: Twist,
}

/// `simulation_interfaces/srv/SetEntityState` request (2.x; 1.5.1's has no flags).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct SetEntityStateRequest {
    pub entity: String,
    pub state: EntityState,
    pub set_pose: bool,
    pub set_twist: bool,
    pub set_acceleration: bool,
}

/// `simulation_interfaces/msg/Resource`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Resource {
    pub uri: String,
    pub resource_string: String,
}

/// `simulation_interfaces/srv/SpawnEntity` request (2.x's form; 1.5.1's `uri` and
/// `resource_string` are the two strings of `entity_resource`, the same CDR).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct SpawnEntityRequest {
    pub name: String,
    pub allow_renaming: bool,
    pub entity_resource: Resource,
    pub entity_namespace: String,
    pub initial_pose: super::msgs::PoseStamped,
}

/// The same request from a release 1.x client (Jazzy's 1.5.1).
#[derive(Deserialize)]
struct SetEntityStateRequestV1 {
    entity: String,
    state: EntityState,
}

/// The services, served at `~/<name>`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SimService {
    GetSimulatorFeatures,
    ResetSimulation,
    StepSimulation,
    GetSimulationState,
    SetSimulationState,
    GetEntities,
    GetEntitiesStates,
    GetEntityState,
    SetEntityState,
    SpawnEntity,
    DeleteEntity,
}

// The hashes of Jazzy's release 1.5.1 as Jazzy's rosidl computes them (the build of
// tests/jazzy/build-msgs writes them to share/simulation_interfaces/srv/<Type>.json;
// tests/python/test_rclpy_jazzy.py checks what the endpoints announce against those files).
// Release 2.1.0's differ for SetEntityState (RIHS01_fba636c9...) and SpawnEntity
// (RIHS01_66860313...) only.
srv! {
    GET_SIMULATOR_FEATURES = "simulation_interfaces/srv/GetSimulatorFeatures",
        "RIHS01_abb9439c8cf196722a469fb6c68b44b484f198c2a1356ac38849a29c2a20a794",
        "RIHS01_982b8c1adef1d556f6ecdc019d1269fc39413626a9222d73b4fc874bd798b7db",
        "RIHS01_ede4dc8227cbb2f86a24612c999dcaa67d17dab21dab566cefdc233e7a2a65d1";
    RESET_SIMULATION = "simulation_interfaces/srv/ResetSimulation",
        "RIHS01_4ce285d7ff9b8ac70dcc95161f32bf54c05a6f4b13427990e41ab40c36c39646",
        "RIHS01_2c766d09c3aa30f01fadc55a42fd760b63db358c7d1d3b6a64ea9978225ffbc7",
        "RIHS01_718428121e0f1755720878d3c28f1688da7581ee5a5d56d26d10d941a28a50a0";
    STEP_SIMULATION = "simulation_interfaces/srv/StepSimulation",
        "RIHS01_913fe0653690ce6bf8f09f316e6a626747012e9fca31e26719910d417aa8565c",
        "RIHS01_cda33f6887815f3dce0f90e61fd8efd39bda13ae264ddede15c33fbad890630e",
        "RIHS01_5b4acf2d0ce7c3fc125d0bef2acb9b5a81377e80db6b696b81beeffb9824fb5c";
    GET_SIMULATION_STATE = "simulation_interfaces/srv/GetSimulationState",
        "RIHS01_3362dcebee4b1afebbf9c4beee5c79c1455385aded62092a892d61fde8644f30",
        "RIHS01_c6d65bc5c0a95ca2886bc57f146f803e01722c84ddb5acd5f32a4417f55eecfb",
        "RIHS01_dc80ce852a5ab04c2b23cdd47910cee1bcc46e0f1931cac85825e6916b15517f";
    SET_SIMULATION_STATE = "simulation_interfaces/srv/SetSimulationState",
        "RIHS01_a868b916dce49974f637ba252141258c4b07b0c06858b88af560e3eb6bfbcb30",
        "RIHS01_73283477d36ba619db2ac37a3e599077ca244502c9d8ca2a7183afcb2224f476",
        "RIHS01_6351aebf2bbf06e2993977918b944240f7403b532a9e4a344c53e71a56afd174";
    GET_ENTITIES = "simulation_interfaces/srv/GetEntities",
        "RIHS01_cb90004c48cd50f37732fb008e22c34c261dd680a723bf0f85d8437ea4498bf7",
        "RIHS01_f0a4c6c0c39c87f84cbd1ea31956b9f39b3fa538ae9c4aa7fc243a32360e8c70",
        "RIHS01_dd1916edbdc659d355e77980b16ed6eb4d41d5ff445557931ed65c58b00f7b2c";
    GET_ENTITIES_STATES = "simulation_interfaces/srv/GetEntitiesStates",
        "RIHS01_0a76170d0c1c90e1eaf805cfab78ea801d1f82df309a28c1f0fae4b570f19754",
        "RIHS01_0af5302d3526834e83bd9861fbcc5214af2b9a4b0c93a965840fb1a6c2891724",
        "RIHS01_b651848f4d93a2b0ec5ec3f36659297ca30547c499f933eb279b60f8be434315";
    GET_ENTITY_STATE = "simulation_interfaces/srv/GetEntityState",
        "RIHS01_749c91f2a2353d98367b64f2995a0f5842ce92a08ec1ffb3e185540a91557fb5",
        "RIHS01_580141cc957c4ee99a7e46bc545db351ab9ce6c3099d4092b1186ddc6a38bd5a",
        "RIHS01_125f1ca9dc2fc072443deb28587bbb1026fa34db4dfaf59e9a6b7128e0c81331";
    SET_ENTITY_STATE = "simulation_interfaces/srv/SetEntityState",
        "RIHS01_ca210e7d2b66629ae133c8e1edf5246e618106d75c78ed0556c0e7a33c59ee5e",
        "RIHS01_95cdfbffcd9c4d0133b2079bdcadd4420ce86dd255c11a3dfed7f9f907fd304d",
        "RIHS01_bbd9bcb2def000f1ed8cb9482abff46c5a11cfe4184203f336b920f249d757f4";
    SPAWN_ENTITY = "simulation_interfaces/srv/SpawnEntity",
        "RIHS01_d4c086345d4194a5fc4c9ae45095736ca4062b5cdac4d06a42dec93d683e03cf",
        "RIHS01_fdcf97087f59eed1ad0b75696ea97ffbb44d104f62f177fcd5a31ab67c6fc923",
        "RIHS01_be8c9fc03b6faaf95570949c80195c8ca75dd99f7efc23262309d497b2923982";
    DELETE_ENTITY = "simulation_interfaces/srv/DeleteEntity",
        "RIHS01_ff7e96a5b83dc8e2bb34b8b034480028b3a24d9f8376b2c0590bac3704be3e28",
        "RIHS01_4b41b2ebdc313a0c98c7c2218849edc8b7b905fd759a23b68c576496a47dc792",
        "RIHS01_2f68929b527a3bbee03637a1c8192f2aa2982807738389aa0781f8e785673ca7";
}

impl SimService {
    pub const ALL: [SimService; 11] = [
        SimService::GetSimulatorFeatures,
        SimService::ResetSimulation,
        SimService::StepSimulation,
        SimService::GetSimulationState,
        SimService::SetSimulationState,
        SimService::GetEntities,
        SimService::GetEntitiesStates,
        SimService::GetEntityState,
        SimService::SetEntityState,
        SimService::SpawnEntity,
        SimService::DeleteEntity,
    ];

    /// The service's name under the node (`~/<name>`), as Gazebo names them under its node.
    pub fn name(self) -> &'static str {
        match self {
            SimService::GetSimulatorFeatures => "get_simulator_features",
            SimService::ResetSimulation => "reset_simulation",
            SimService::StepSimulation => "step_simulation",
            SimService::GetSimulationState => "get_simulation_state",
            SimService::SetSimulationState => "set_simulation_state",
            SimService::GetEntities => "get_entities",
            SimService::GetEntitiesStates => "get_entities_states",
            SimService::GetEntityState => "get_entity_state",
            SimService::SetEntityState => "set_entity_state",
            SimService::SpawnEntity => "spawn_entity",
            SimService::DeleteEntity => "delete_entity",
        }
    }

    pub fn srv_type(self) -> &'static SrvType {
        match self {
            SimService::GetSimulatorFeatures => &GET_SIMULATOR_FEATURES,
            SimService::ResetSimulation => &RESET_SIMULATION,
            SimService::StepSimulation => &STEP_SIMULATION,
            SimService::GetSimulationState => &GET_SIMULATION_STATE,
            SimService::SetSimulationState => &SET_SIMULATION_STATE,
            SimService::GetEntities => &GET_ENTITIES,
            SimService::GetEntitiesStates => &GET_ENTITIES_STATES,
            SimService::GetEntityState => &GET_ENTITY_STATE,
            SimService::SetEntityState => &SET_ENTITY_STATE,
            SimService::SpawnEntity => &SPAWN_ENTITY,
            SimService::DeleteEntity => &DELETE_ENTITY,
        }
    }

    /// Reads a request of this service (CDR with its encapsulation header).
    pub fn decode(self, cdr: &[u8]) -> Result<SimRequest, DecodeError> {
        #[derive(Deserialize)]
        struct One<T>(T);
        Ok(match self {
            SimService::GetSimulatorFeatures => SimRequest::Features,
            SimService::GetSimulationState => SimRequest::GetState,
            SimService::ResetSimulation => SimRequest::Reset {
                scope: from_cdr::<One<u8>>(cdr)?.0,
            },
            SimService::StepSimulation => SimRequest::Step {
                steps: from_cdr::<One<u64>>(cdr)?.0,
            },
            SimService::SetSimulationState => SimRequest::SetState {
                state: from_cdr::<One<u8>>(cdr)?.0,
            },
            SimService::GetEntities | SimService::GetEntitiesStates => SimRequest::Entities {
                filters: from_cdr::<One<EntityFilters>>(cdr)?.0,
                states: self == SimService::GetEntitiesStates,
            },
            SimService::GetEntityState => SimRequest::GetEntity {
                entity: from_cdr::<One<String>>(cdr)?.0,
            },
            SimService::SpawnEntity => SimRequest::Spawn(Box::new(from_cdr(cdr)?)),
            SimService::DeleteEntity => SimRequest::Delete {
                entity: from_cdr::<One<String>>(cdr)?.0,
            },
            SimService::SetEntityState => {
                SimRequest::SetEntity(Box::new(match from_cdr::<SetEntityStateRequest>(cdr) {
                    Ok(r) => r,
                    Err(e) => match from_cdr::<SetEntityStateRequestV1>(cdr) {
                        Ok(v1) => SetEntityStateRequest {
                            entity: v1.entity,
                            state: v1.state,
                            set_pose: true,
                            set_twist: true,
                            set_acceleration: false,
                        },
                        Err(_) => return Err(e),
                    },
                }))
            }
        })
    }
}

/// A request as read, for the loop (all but `Features`, which the DDS thread answers).
#[derive(Clone, Debug, PartialEq)]
pub enum SimRequest {
    Features,
    Reset {
        scope: u8,
    },
    Step {
        steps: u64,
    },
    GetState,
    SetState {
        state: u8,
    },
    Entities {
        filters: EntityFilters,
        states: bool,
    },
    GetEntity {
        entity: String,
    },
    SetEntity(Box<SetEntityStateRequest>),
    Spawn(Box<SpawnEntityRequest>),
    Delete {
        entity: String,
    },
}

/// A response, to be written as CDR.
#[derive(Clone, Debug, PartialEq)]
pub enum SimResponse {
    Features(SimulatorFeatures),
    /// `ResetSimulation`, `StepSimulation`, `SetSimulationState`, `SetEntityState`.
    Result(SimResult),
    State {
        state: u8,
        result: SimResult,
    },
    Entities {
        result: SimResult,
        entities: Vec<String>,
        /// `GetEntitiesStates`: one per entity.
        states: Option<Vec<EntityState>>,
    },
    Entity {
        result: SimResult,
        state: EntityState,
    },
    /// `SpawnEntity`.
    Spawned {
        result: SimResult,
        entity_name: String,
    },
}

impl SimResponse {
    /// What `GetSimulatorFeatures` answers.
    pub fn features() -> Self {
        SimResponse::Features(SimulatorFeatures {
            features: FEATURES.to_vec(),
            spawn_formats: Vec::new(),
            custom_info: CUSTOM_INFO.into(),
        })
    }

    pub fn to_cdr(&self, buf: &mut Vec<u8>) {
        match self {
            SimResponse::Features(f) => to_cdr(f, buf),
            SimResponse::Result(r) => to_cdr(r, buf),
            SimResponse::State { state, result } => to_cdr(&(state, result), buf),
            SimResponse::Entities {
                result,
                entities,
                states: None,
            } => to_cdr(&(result, entities), buf),
            SimResponse::Entities {
                result,
                entities,
                states: Some(s),
            } => to_cdr(&(result, entities, s), buf),
            SimResponse::Entity { result, state } => to_cdr(&(result, state), buf),
            SimResponse::Spawned {
                result,
                entity_name,
            } => to_cdr(&(result, entity_name), buf),
        }
    }
}

/// Whether an entity named `name`, a sphere of `radius` [m] at `position`, passes `filters`
/// (name regex, categories, bounds: sphere or box); an error result for a filter quadsim does
/// not support (tags, convex hulls) or one that is malformed.
pub fn passes(
    filters: &EntityFilters,
    name: &str,
    position: &nalgebra::Vector3<f64>,
    radius: f64,
) -> Result<bool, SimResult> {
    let unsupported = |why: &str| SimResult::err(result::FEATURE_UNSUPPORTED, why);
    if !filters.tags.tags.is_empty() {
        return Err(unsupported(
            "entities have no tags (no ENTITY_TAGS feature)",
        ));
    }
    if !filters.filter.is_empty() {
        let re = regex::Regex::new(&filters.filter).map_err(|e| {
            SimResult::err(
                result::OPERATION_FAILED,
                format!(
                    "filter {:?} is not a regular expression: {e}",
                    filters.filter
                ),
            )
        })?;
        if !re.is_match(name) {
            return Ok(false);
        }
    }
    if !filters.categories.is_empty() && !filters.categories.contains(&CATEGORY_ROBOT) {
        return Ok(false);
    }
    let v = nalgebra::Vector3::from;
    let b = &filters.bounds;
    let bad = |why: &str| SimResult::err(result::OPERATION_FAILED, why);
    match b.kind {
        BOUNDS_EMPTY => Ok(true),
        BOUNDS_SPHERE => match b.points.as_slice() {
            [c, r, ..] => Ok((position - v(c)).norm() <= r.x + radius),
            _ => Err(bad(
                "sphere bounds need two points: the centre and (radius, _, _)",
            )),
        },
        BOUNDS_BOX => match b.points.as_slice() {
            [a, c, ..] => {
                let (a, c) = (v(a), v(c));
                let (lo, hi) = (a.inf(&c), a.sup(&c));
                // The sphere overlaps the box when the box's nearest point is within reach.
                let nearest = position.sup(&lo).inf(&hi);
                Ok((position - nearest).norm() <= radius)
            }
            _ => Err(bad("box bounds need two points: opposite corners")),
        },
        _ => Err(unsupported(
            "only sphere and box bounds (no ENTITY_BOUNDS_CONVEX)",
        )),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn with_bounds(kind: u8, points: &[[f64; 3]]) -> EntityFilters {
        EntityFilters {
            bounds: Bounds {
                kind,
                points: points
                    .iter()
                    .map(|p| Vector3 {
                        x: p[0],
                        y: p[1],
                        z: p[2],
                    })
                    .collect(),
            },
            ..EntityFilters::default()
        }
    }

    #[test]
    fn filters_by_name_category_and_bounds() {
        let at = nalgebra::Vector3::new(1.0, 2.0, 3.0);
        let all = EntityFilters::default();
        assert_eq!(passes(&all, "quad", &at, 0.2), Ok(true));
        let named = |f: &str| EntityFilters {
            filter: f.into(),
            ..EntityFilters::default()
        };
        assert_eq!(passes(&named("^qu"), "quad", &at, 0.2), Ok(true));
        assert_eq!(passes(&named("ad$"), "quad", &at, 0.2), Ok(true));
        assert_eq!(passes(&named("^ad"), "quad", &at, 0.2), Ok(false));
        assert_eq!(
            passes(&named("("), "quad", &at, 0.2).map_err(|e| e.result),
            Err(result::OPERATION_FAILED)
        );
        let humans = EntityFilters {
            categories: vec![2],
            ..EntityFilters::default()
        };
        assert_eq!(passes(&humans, "quad", &at, 0.2), Ok(false));
        // A sphere of radius 1 about (1, 2, 4.1) reaches a 0.2 m vehicle at (1, 2, 3); not at 4.3.
        let s = |z: f64| with_bounds(BOUNDS_SPHERE, &[[1.0, 2.0, z], [1.0, 0.0, 0.0]]);
        assert_eq!(passes(&s(4.1), "quad", &at, 0.2), Ok(true));
        assert_eq!(passes(&s(4.3), "quad", &at, 0.2), Ok(false));
        // Corners in any order.
        let b = with_bounds(BOUNDS_BOX, &[[5.0, 5.0, 5.0], [0.0, 0.0, 0.0]]);
        assert_eq!(passes(&b, "quad", &at, 0.2), Ok(true));
        let b = with_bounds(BOUNDS_BOX, &[[-5.0, -5.0, -5.0], [5.0, 5.0, 2.85]]);
        assert_eq!(passes(&b, "quad", &at, 0.2), Ok(true));
        let b = with_bounds(BOUNDS_BOX, &[[-5.0, -5.0, -5.0], [5.0, 5.0, 2.5]]);
        assert_eq!(passes(&b, "quad", &at, 0.2), Ok(false));
        let code = |f: &EntityFilters| passes(f, "quad", &at, 0.2).map_err(|e| e.result);
        assert_eq!(
            code(&with_bounds(2, &[[0.0; 3]; 4])),
            Err(result::FEATURE_UNSUPPORTED)
        );
        assert_eq!(
            code(&with_bounds(BOUNDS_SPHERE, &[[0.0; 3]])),
            Err(result::OPERATION_FAILED)
        );
        let tagged = EntityFilters {
            tags: TagsFilter {
                tags: vec!["x".into()],
                filter_mode: 0,
            },
            ..EntityFilters::default()
        };
        assert_eq!(code(&tagged), Err(result::FEATURE_UNSUPPORTED));
    }

    #[test]
    fn set_entity_state_requests_of_both_releases_are_read() {
        let mut req = SetEntityStateRequest {
            entity: "quad".into(),
            set_pose: true,
            ..SetEntityStateRequest::default()
        };
        req.state.pose.position.z = 4.0;
        req.state.pose.orientation.w = 1.0;
        let mut cdr = Vec::new();
        to_cdr(&req, &mut cdr);
        let got = SimService::SetEntityState.decode(&cdr).unwrap();
        assert_eq!(got, SimRequest::SetEntity(Box::new(req.clone())));
        // 1.x: no flags; everything but the acceleration is set.
        to_cdr(&(&req.entity, &req.state), &mut cdr);
        let SimRequest::SetEntity(v1) = SimService::SetEntityState.decode(&cdr).unwrap() else {
            panic!("not a SetEntity");
        };
        assert_eq!(
            (v1.set_pose, v1.set_twist, v1.set_acceleration),
            (true, true, false)
        );
        assert_eq!(v1.state, req.state);
        assert!(SimService::SetEntityState.decode(&cdr[..10]).is_err());
    }
    fn hex(s: &str) -> Vec<u8> {
        (0..s.len())
            .step_by(2)
            .map(|i| u8::from_str_radix(&s[i..i + 2], 16).unwrap())
            .collect()
    }

    /// The requests as Jazzy's rclpy serializes them (`rclpy.serialization.serialize_message`),
    /// built from release 1.5.1 and from 2.1.0 by tests/jazzy/build-msgs (the padding bytes are
    /// whatever rclpy left there): `SetEntityState` of `quad` to (1, -2, 10), twist x 0.5
    /// (2.1.0: `set_pose` only), and `SpawnEntity` of `scout`, renaming allowed, from
    /// `model://x` / `<sdf/>` under `ns` at (5, 6, 2).
    const SET_1_5_1: &str = "00010000050000007175616400000000000000000000000006000000776f72\
        6c6400a5a5000000000000f03f00000000000000c00000000000002440000000000000000000000000000000\
        000000000000000000000000000000f03f000000000000e03f00000000000000000000000000000000000000\
        0000000000000000000000000000000000000000000000000000000000000000000000000000000000000000\
        00000000000000000000000000000000000000000000000000";
    const SET_2_1_0: &str = "00010000050000007175616400000000000000000000000006000000776f72\
        6c640053f8000000000000f03f00000000000000c00000000000002440000000000000000000000000000000\
        000000000000000000000000000000f03f000000000000e03f00000000000000000000000000000000000000\
        0000000000000000000000000000000000000000000000000000000000000000000000000000000000000000\
        00000000000000000000000000000000000000000000000000010000";
    const SPAWN_1_5_1: &str = "000100000600000073636f75740001000a0000006d6f64656c3a2f2f780000\
        00070000003c7364662f3e00a3030000006e7300a7000000000000000006000000776f726c64000000b07753\
        a700000000000014400000000000001840000000000000004000000000000000000000000000000000000000\
        0000000000000000000000f03f";
    const SPAWN_2_1_0: &str = "000100000600000073636f75740001000a0000006d6f64656c3a2f2f780000\
        00070000003c7364662f3e00fa030000006e7300fa000000000000000006000000776f726c64000000e070b4\
        fa00000000000014400000000000001840000000000000004000000000000000000000000000000000000000\
        0000000000000000000000f03f";

    #[test]
    fn rclpy_requests_of_jazzy_1_5_1_and_of_2_1_0_are_read() {
        let set = |h: &str| match SimService::SetEntityState.decode(&hex(h)).unwrap() {
            SimRequest::SetEntity(r) => r,
            other => panic!("{other:?}"),
        };
        let (v1, v2) = (set(SET_1_5_1), set(SET_2_1_0));
        for r in [&v1, &v2] {
            assert_eq!(r.entity, "quad");
            assert_eq!(r.state.header.frame_id, "world");
            let p = &r.state.pose.position;
            assert_eq!((p.x, p.y, p.z), (1.0, -2.0, 10.0));
            assert_eq!(r.state.pose.orientation.w, 1.0);
            assert_eq!(r.state.twist.linear.x, 0.5);
        }
        let flags = |r: &SetEntityStateRequest| (r.set_pose, r.set_twist, r.set_acceleration);
        assert_eq!(flags(&v1), (true, true, false)); // 1.5.1: pose and twist
        assert_eq!(flags(&v2), (true, false, false)); // as the 2.1.0 client asked
        let spawn = |h: &str| match SimService::SpawnEntity.decode(&hex(h)).unwrap() {
            SimRequest::Spawn(r) => r,
            other => panic!("{other:?}"),
        };
        for r in [spawn(SPAWN_1_5_1), spawn(SPAWN_2_1_0)] {
            assert_eq!((r.name.as_str(), r.allow_renaming), ("scout", true));
            assert_eq!(r.entity_resource.uri, "model://x");
            assert_eq!(r.entity_resource.resource_string, "<sdf/>");
            assert_eq!(r.entity_namespace, "ns");
            assert_eq!(r.initial_pose.header.frame_id, "world");
            let p = &r.initial_pose.pose.position;
            assert_eq!((p.x, p.y, p.z), (5.0, 6.0, 2.0));
            assert_eq!(r.initial_pose.pose.orientation.w, 1.0);
        }
    }
}
