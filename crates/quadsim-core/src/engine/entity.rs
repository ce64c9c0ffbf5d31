//! Reading and setting a vehicle's state between two ticks (ROS 2 Simulation Interfaces'
//! `GetEntityState` / `SetEntityState`): a teleport takes effect at the tick boundary where it
//! is asked for, and is kept, as the exact state it produced, for the recording (so that resim
//! puts the same bits back at the same boundary).

use nalgebra::{Quaternion, Vector3};

use super::Engine;
use crate::dynamics::{rotate, rotate_inverse, RigidBody};
use crate::time::Stamp;

/// A change to a vehicle's state; each part is optional and the rest is kept. Velocities are
/// in the world frame (as /twist publishes them); an orientation need not be of unit norm.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct EntityPatch {
    pub position: Option<Vector3<f64>>,
    pub orientation: Option<Quaternion<f64>>,
    pub velocity: Option<Vector3<f64>>,
    pub angular_velocity: Option<Vector3<f64>>,
}

/// Why a patch was refused (nothing changed).
#[derive(Clone, Copy, Debug, PartialEq, thiserror::Error)]
pub enum PatchError {
    #[error("no vehicle {0}")]
    NoVehicle(usize),
    #[error("the orientation is not a rotation (norm {0}; a quaternion of norm near 1 is)")]
    Orientation(f64),
    #[error("the {0} is not finite")]
    NonFinite(&'static str),
    #[error("the position is below the ground (z = {0} m < 0)")]
    BelowGround(f64),
}

/// A teleport as it took effect: at the boundary before tick `tick` + 1, vehicle `vehicle` was
/// put at `body`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EntityStateSet {
    pub tick: u64,
    pub vehicle: usize,
    pub body: RigidBody,
}

/// A vehicle's ground-truth state now, in the world frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EntityView {
    /// The current tick's stamp.
    pub stamp: Stamp,
    pub body: RigidBody,
    /// Angular velocity in the world frame [rad/s] (`body.w` is in the body frame).
    pub angular_velocity: Vector3<f64>,
    /// Linear and angular acceleration in the world frame [m/s², rad/s²].
    pub linear_acceleration: Vector3<f64>,
    pub angular_acceleration: Vector3<f64>,
}

/// How far from 1 a quaternion's norm may be: further, it is not meant as a rotation.
const NORM_TOLERANCE: f64 = 1e-3;

impl Engine {
    /// Vehicle `v`'s state now (after any teleport at this boundary).
    pub fn entity(&self, v: usize) -> Option<EntityView> {
        if !self.is_active(v) {
            return None;
        }
        let vehicle = self.vehicles.get(v)?;
        let body = *vehicle.body();
        let (lin, ang) = vehicle.acceleration();
        Some(EntityView {
            stamp: self.stamp(self.tick),
            angular_velocity: rotate(&body.q, &body.w),
            body,
            linear_acceleration: lin,
            angular_acceleration: ang,
        })
    }

    /// Applies `patch` to vehicle `v` now, before the next tick; returns the state it made.
    /// Unset parts keep their world-frame values (a new orientation keeps the angular velocity
    /// in the world frame). With ground contact on, a position below z = 0 is refused.
    pub fn set_entity_state(
        &mut self,
        v: usize,
        patch: &EntityPatch,
    ) -> Result<RigidBody, PatchError> {
        let ground = self.spec.config.ground.enabled;
        if !self.is_active(v) {
            return Err(PatchError::NoVehicle(v));
        }
        let vehicle = self.vehicles.get(v).ok_or(PatchError::NoVehicle(v))?;
        let old = *vehicle.body();
        let finite = |x: &Vector3<f64>, what| {
            x.iter()
                .all(|c| c.is_finite())
                .then_some(*x)
                .ok_or(PatchError::NonFinite(what))
        };
        let p = patch
            .position
            .map_or(Ok(old.p), |p| finite(&p, "position"))?;
        if ground && p.z < 0.0 {
            return Err(PatchError::BelowGround(p.z));
        }
        let q = match patch.orientation {
            None => old.q,
            Some(q) => {
                let n = q.norm();
                if !n.is_finite() || (n - 1.0).abs() > NORM_TOLERANCE {
                    return Err(PatchError::Orientation(n));
                }
                q / n
            }
        };
        let v_world = patch
            .velocity
            .map_or(Ok(old.v), |x| finite(&x, "velocity"))?;
        let w_world = patch
            .angular_velocity
            .map_or(Ok(rotate(&old.q, &old.w)), |x| {
                finite(&x, "angular velocity")
            })?;
        let body = RigidBody {
            p,
            q,
            v: v_world,
            w: if patch.angular_velocity.is_none() && patch.orientation.is_none() {
                old.w
            } else {
                rotate_inverse(&q, &w_world)
            },
        };
        self.set_body(v, body);
        Ok(body)
    }

    /// Puts vehicle `v` at exactly `body` now (what resim does with a recorded teleport);
    /// false if there is no such vehicle.
    pub fn set_body(&mut self, v: usize, body: RigidBody) -> bool {
        let Some(vehicle) = self.vehicles.get_mut(v) else {
            return false;
        };
        vehicle.set_body(body);
        self.entity_states_set.push(EntityStateSet {
            tick: self.tick,
            vehicle: v,
            body,
        });
        true
    }

    /// Every teleport so far, in order.
    pub fn entity_states_set(&self) -> &[EntityStateSet] {
        &self.entity_states_set
    }
}

/// Teleports as the recording's `quadsim.stats` metadata holds them (`entity_states`): one
/// `tick:vehicle:px py pz qw qx qy qz vx vy vz wx wy wz` per teleport (the body exactly: each
/// number in the shortest form that reads back to the same bits), separated by `;`.
pub fn format_entity_states(sets: &[EntityStateSet]) -> String {
    let one = |s: &EntityStateSet| format!("{}:{}:{}", s.tick, s.vehicle, format_body(&s.body));
    sets.iter().map(one).collect::<Vec<_>>().join(";")
}

/// The resets of [`super::Engine::reset_ticks`] for `quadsim.stats`: `tick` for vehicle 0 (as
/// recordings of one vehicle always had it), `tick:vehicle` for the others, comma-separated.
pub fn format_resets(resets: &[(u64, usize)]) -> String {
    let one = |&(tick, v): &(u64, usize)| match v {
        0 => tick.to_string(),
        v => format!("{tick}:{v}"),
    };
    resets.iter().map(one).collect::<Vec<_>>().join(",")
}

/// Reads what [`format_resets`] wrote; the entry that does not read, on error.
pub fn parse_resets(text: &str) -> Result<Vec<(u64, usize)>, String> {
    text.split(',')
        .filter(|e| !e.is_empty())
        .map(|e| {
            let (tick, v) = e.split_once(':').unwrap_or((e, "0"));
            tick.parse()
                .ok()
                .zip(v.parse().ok())
                .ok_or_else(|| e.to_string())
        })
        .collect()
}

/// A body as `px py pz qw qx qy qz vx vy vz wx wy wz`, each number in the shortest form that
/// reads back to the same bits.
pub(super) fn format_body(body: &RigidBody) -> String {
    let xs: Vec<String> = body.to_array().iter().map(|x| format!("{x:?}")).collect();
    xs.join(" ")
}

/// Reads what [`format_body`] wrote.
pub(super) fn parse_body(text: &str) -> Option<RigidBody> {
    let xs: Vec<f64> = text
        .split(' ')
        .map(|x| x.parse().ok())
        .collect::<Option<_>>()?;
    let [px, py, pz, qw, qx, qy, qz, vx, vy, vz, wx, wy, wz] = xs[..] else {
        return None;
    };
    Some(RigidBody {
        p: Vector3::new(px, py, pz),
        q: Quaternion::new(qw, qx, qy, qz),
        v: Vector3::new(vx, vy, vz),
        w: Vector3::new(wx, wy, wz),
    })
}

/// Reads what [`format_entity_states`] wrote; the entry that does not read, on error.
pub fn parse_entity_states(text: &str) -> Result<Vec<EntityStateSet>, String> {
    text.split(';')
        .filter(|e| !e.is_empty())
        .map(|e| {
            let bad = || e.to_string();
            let mut parts = e.splitn(3, ':');
            let tick = parts.next().and_then(|t| t.parse().ok()).ok_or_else(bad)?;
            let vehicle = parts.next().and_then(|v| v.parse().ok()).ok_or_else(bad)?;
            let body = parts.next().and_then(parse_body).ok_or_else(bad)?;
            Ok(EntityStateSet {
                tick,
                vehicle,
                body,
            })
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn resets_read_back_and_one_vehicle_keeps_plain_ticks() {
        let r = [(3, 0), (3, 1), (7, 12)];
        assert_eq!(format_resets(&r), "3,3:1,7:12");
        assert_eq!(parse_resets("3,3:1,7:12").unwrap(), r);
        assert_eq!(parse_resets("").unwrap(), []);
        assert_eq!(parse_resets("5,x").unwrap_err(), "x");
        assert_eq!(parse_resets("5:").unwrap_err(), "5:");
    }

    #[test]
    fn teleports_read_back_to_the_same_bits() {
        let body = RigidBody {
            p: Vector3::new(0.1 + 0.2, -1e-300, 5.0),
            q: Quaternion::new(0.6, 0.0, -0.0, 0.8000000000000002),
            v: Vector3::new(1.0 / 3.0, f64::MIN_POSITIVE, -2.5e17),
            w: Vector3::new(0.0, 1e-7, std::f64::consts::PI),
        };
        let sets = [
            EntityStateSet {
                tick: 7,
                vehicle: 0,
                body,
            },
            EntityStateSet {
                tick: 12,
                vehicle: 2,
                body,
            },
        ];
        let text = format_entity_states(&sets);
        let back = parse_entity_states(&text).unwrap();
        assert_eq!(back, sets);
        let bits = |b: &RigidBody| b.to_array().map(f64::to_bits);
        assert_eq!(bits(&back[0].body), bits(&body));
        assert_eq!(parse_entity_states(""), Ok(vec![]));
        assert_eq!(parse_entity_states("3:0:1 2"), Err("3:0:1 2".into()));
        assert_eq!(parse_entity_states("x:0:1"), Err("x:0:1".into()));
    }
}
