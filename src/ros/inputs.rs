//! The recorded form of the engine's input events: each [`Input`] but a command (which has its
//! vehicle's `cmd` topic) as one `quadsim_msgs/InputEvent` (`msg/msg/InputEvent.msg`), and back.
//! Every number is carried as the engine holds it (f64 in CDR), so that a re-simulation applies
//! the same bits.

use nalgebra::{Quaternion, Vector3};

use crate::dynamics::{rotate, RigidBody};
use crate::engine::{EntityPatch, Input};
use crate::ros::msgs::{self as msg, InputEvent, Parameter};
use crate::time::Stamp;

/// Why a recorded input event does not read.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum InputEventError {
    #[error("kind {0} is not an input event (0 reset .. 5 undecodable)")]
    Kind(u8),
    #[error("vehicle {vehicle} for a {what} (a slot index is needed)")]
    Vehicle { vehicle: i32, what: &'static str },
    #[error("parameter {0:?} has no value of a known type")]
    Parameter(String),
}

fn slot(v: usize) -> i32 {
    i32::try_from(v).unwrap_or(i32::MAX)
}

/// `input` (taken at `tick`, stamped `stamp`) as recorded; `spawn_slot` is the slot a spawn
/// goes to. `None` for a command.
pub fn encode(input: &Input, tick: u64, stamp: Stamp, spawn_slot: usize) -> Option<InputEvent> {
    let mut e = InputEvent {
        stamp: stamp.into(),
        tick,
        vehicle: -1,
        ..InputEvent::default()
    };
    match input {
        Input::Command(_) => return None,
        Input::Undecodable(n) => {
            e.kind = InputEvent::UNDECODABLE;
            e.count = *n;
        }
        Input::Reset(v) => {
            e.kind = InputEvent::RESET;
            e.vehicle = v.map_or(-1, slot);
        }
        Input::SetEntity { vehicle, patch } => {
            e.kind = InputEvent::SET_ENTITY_STATE;
            e.vehicle = slot(*vehicle);
            put_patch(&mut e, patch);
        }
        // Recordings from before the input stream only: as the patch that sets every part.
        Input::SetBody { vehicle, body } => {
            e.kind = InputEvent::SET_ENTITY_STATE;
            e.vehicle = slot(*vehicle);
            put_patch(&mut e, &whole(body));
        }
        Input::Spawn { name, initial } => {
            e.kind = InputEvent::SPAWN;
            e.vehicle = slot(spawn_slot);
            e.name.clone_from(name);
            e.position = (&initial.p).into();
            e.orientation = quaternion(&initial.q);
        }
        Input::Delete(v) => {
            e.kind = InputEvent::DELETE;
            e.vehicle = slot(*v);
        }
        Input::Parameters(changes) => {
            e.kind = InputEvent::PARAMETERS;
            e.parameters = changes
                .iter()
                .map(|(name, v)| Parameter {
                    name: name.clone(),
                    value: v.into(),
                })
                .collect();
        }
    }
    Some(e)
}

/// The patch that puts a vehicle at exactly `body` (its rates in the world frame).
fn whole(body: &RigidBody) -> EntityPatch {
    EntityPatch {
        position: Some(body.p),
        orientation: Some(body.q),
        velocity: Some(body.v),
        angular_velocity: Some(rotate(&body.q, &body.w)),
    }
}

fn quaternion(q: &Quaternion<f64>) -> msg::Quaternion {
    msg::Quaternion {
        w: q.w,
        x: q.i,
        y: q.j,
        z: q.k,
    }
}

fn put_patch(e: &mut InputEvent, p: &EntityPatch) {
    let v3 = |x: &Option<Vector3<f64>>| x.as_ref().map(msg::Vector3::from).unwrap_or_default();
    e.set_position = p.position.is_some();
    e.set_orientation = p.orientation.is_some();
    e.set_velocity = p.velocity.is_some();
    e.set_angular_velocity = p.angular_velocity.is_some();
    e.position = v3(&p.position);
    e.orientation = p.orientation.as_ref().map(quaternion).unwrap_or_default();
    e.velocity = v3(&p.velocity);
    e.angular_velocity = v3(&p.angular_velocity);
}

fn vehicle(e: &InputEvent, what: &'static str) -> Result<usize, InputEventError> {
    usize::try_from(e.vehicle).map_err(|_| InputEventError::Vehicle {
        vehicle: e.vehicle,
        what,
    })
}

/// What [`encode`] wrote: (its tick, the input).
pub fn decode(e: &InputEvent) -> Result<(u64, Input), InputEventError> {
    let v3 = |x: &msg::Vector3| Vector3::from(x);
    let o = &e.orientation;
    let q = Quaternion::new(o.w, o.x, o.y, o.z);
    let input = match e.kind {
        InputEvent::UNDECODABLE => Input::Undecodable(e.count),
        InputEvent::RESET => Input::Reset(usize::try_from(e.vehicle).ok()),
        InputEvent::SET_ENTITY_STATE => Input::SetEntity {
            vehicle: vehicle(e, "teleport")?,
            patch: EntityPatch {
                position: e.set_position.then(|| v3(&e.position)),
                orientation: e.set_orientation.then_some(q),
                velocity: e.set_velocity.then(|| v3(&e.velocity)),
                angular_velocity: e.set_angular_velocity.then(|| v3(&e.angular_velocity)),
            },
        },
        InputEvent::SPAWN => Input::Spawn {
            name: e.name.clone(),
            initial: RigidBody {
                q,
                ..RigidBody::at_rest(v3(&e.position))
            },
        },
        InputEvent::DELETE => Input::Delete(vehicle(e, "deletion")?),
        InputEvent::PARAMETERS => Input::Parameters(
            e.parameters
                .iter()
                .map(|p| {
                    let v = p.value.value();
                    v.map(|v| (p.name.clone(), v))
                        .ok_or_else(|| InputEventError::Parameter(p.name.clone()))
                })
                .collect::<Result<_, _>>()?,
        ),
        k => return Err(InputEventError::Kind(k)),
    };
    Ok((e.tick, input))
}

/// One line for a person: what `input` did (`info`); `names` names the vehicles, `slot` is
/// the one a spawn takes.
pub fn describe(input: &Input, names: &dyn Fn(usize) -> String, slot: usize) -> String {
    let xyz = |v: &Vector3<f64>| format!("[{}, {}, {}]", v.x, v.y, v.z);
    match input {
        Input::Command(c) => format!("command for {}", names(c.vehicle)),
        Input::Undecodable(n) => format!("{n} undecodable command(s)"),
        Input::Reset(None) => "reset (every vehicle)".into(),
        Input::Reset(Some(v)) => format!("reset {}", names(*v)),
        Input::SetEntity { vehicle, patch } => {
            let mut parts = Vec::new();
            if let Some(p) = &patch.position {
                parts.push(format!("position {}", xyz(p)));
            }
            if let Some(q) = &patch.orientation {
                parts.push(format!("orientation [{}, {}, {}, {}]", q.w, q.i, q.j, q.k));
            }
            if let Some(v) = &patch.velocity {
                parts.push(format!("velocity {}", xyz(v)));
            }
            if let Some(w) = &patch.angular_velocity {
                parts.push(format!("angular velocity {}", xyz(w)));
            }
            format!("set_entity_state {}: {}", names(*vehicle), parts.join(", "))
        }
        Input::SetBody { vehicle, body } => {
            format!(
                "set_entity_state {}: position {}",
                names(*vehicle),
                xyz(&body.p)
            )
        }
        Input::Spawn { name, initial } => {
            format!("spawned {name} (vehicle {slot}) at {}", xyz(&initial.p))
        }
        Input::Delete(v) => format!("deleted vehicle {v} ({})", names(*v)),
        Input::Parameters(changes) => {
            let each: Vec<String> = changes
                .iter()
                .map(|(k, v)| format!("{k} := {}", value_text(v)))
                .collect();
            format!("parameters {}", each.join(", "))
        }
    }
}

fn value_text(v: &crate::config::ParamValue) -> String {
    use crate::config::ParamValue as P;
    match v {
        P::Bool(x) => x.to_string(),
        P::Integer(x) => x.to_string(),
        P::Double(x) => format!("{x:?}"),
        P::String(x) => format!("{x:?}"),
        P::BoolArray(x) => format!("{x:?}"),
        P::IntegerArray(x) => format!("{x:?}"),
        P::DoubleArray(x) => format!("{x:?}"),
        P::StringArray(x) => format!("{x:?}"),
    }
}

/// The kind of `input` as `quadsim.stats`' `inputs` summary counts it.
pub fn kind_name(input: &Input) -> &'static str {
    match input {
        Input::Command(_) => "command",
        Input::Undecodable(_) => "undecodable",
        Input::Reset(_) => "reset",
        Input::SetEntity { .. } | Input::SetBody { .. } => "set_entity_state",
        Input::Spawn { .. } => "spawn",
        Input::Delete(_) => "delete",
        Input::Parameters(_) => "parameters",
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::ParamValue;
    use crate::ros::msgs::{from_cdr, to_cdr};

    fn round_trip(input: Input) -> Input {
        let e = encode(&input, 42, Stamp::from_nanos(42_000_000), 3).unwrap();
        let mut cdr = Vec::new();
        to_cdr(&e, &mut cdr);
        let back: InputEvent = from_cdr(&cdr).unwrap();
        assert_eq!(back, e);
        let (tick, input) = decode(&back).unwrap();
        assert_eq!(tick, 42);
        input
    }

    #[test]
    fn every_event_reads_back_to_the_same_bits() {
        let patch = EntityPatch {
            position: Some(Vector3::new(0.1 + 0.2, -1e-300, 5.0)),
            orientation: Some(Quaternion::new(0.6, 0.0, -0.0, 0.8000000000000002)),
            velocity: None,
            angular_velocity: Some(Vector3::new(1.0 / 3.0, f64::MIN_POSITIVE, -2.5e17)),
        };
        let spawn = Input::Spawn {
            name: "scout".into(),
            initial: RigidBody {
                q: Quaternion::new(0.0, 0.0, 0.0, 1.0),
                ..RigidBody::at_rest(Vector3::new(10.0, -3.5, 0.25))
            },
        };
        for input in [
            Input::Undecodable(7),
            Input::Reset(None),
            Input::Reset(Some(2)),
            Input::SetEntity { vehicle: 1, patch },
            spawn,
            Input::Delete(4),
            Input::Parameters(vec![
                ("command.timeout".into(), ParamValue::Double(0.15)),
                ("publish.tf_rate_hz".into(), ParamValue::Integer(10)),
            ]),
        ] {
            let back = round_trip(input.clone());
            assert_eq!(back, input);
            if let (Input::SetEntity { patch: a, .. }, Input::SetEntity { patch: b, .. }) =
                (&back, &input)
            {
                let bits = |p: &EntityPatch| p.position.map(|v| v.map(f64::to_bits));
                assert_eq!(bits(a), bits(b));
            }
        }
        assert_eq!(
            encode(
                &Input::Spawn {
                    name: "x".into(),
                    initial: RigidBody::at_rest(Vector3::zeros())
                },
                0,
                Stamp::ZERO,
                3
            )
            .map(|e| e.vehicle),
            Some(3)
        );
    }

    #[test]
    fn a_bad_event_is_named() {
        let e = InputEvent {
            kind: 9,
            ..InputEvent::default()
        };
        assert_eq!(decode(&e), Err(InputEventError::Kind(9)));
        let e = InputEvent {
            kind: InputEvent::DELETE,
            vehicle: -1,
            ..InputEvent::default()
        };
        assert!(matches!(decode(&e), Err(InputEventError::Vehicle { .. })));
    }
}
