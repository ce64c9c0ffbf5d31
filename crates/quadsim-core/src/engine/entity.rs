//! Reading and setting a vehicle's state (ROS 2 Simulation Interfaces' `GetEntityState` /
//! `SetEntityState`): a teleport is an input event ([`super::Input::SetEntity`]) that the
//! tick applies at its boundary; a patch is checked when it is asked for, so that the event
//! always applies. Reading a vehicle between two ticks sees the events already due
//! ([`Engine::entity_after`]), as the next tick will apply them.

use nalgebra::{Quaternion, Vector3};

use super::{vehicle::Vehicle, Engine, Inputs};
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

impl EntityPatch {
    /// The patch as a teleport applies it (its orientation of unit norm), or why not: with
    /// ground contact on (`ground`), a position below z = 0 is refused.
    pub fn checked(self, ground: bool) -> Result<EntityPatch, PatchError> {
        let finite = |x: Option<Vector3<f64>>, what| match x {
            Some(x) if !x.iter().all(|c| c.is_finite()) => Err(PatchError::NonFinite(what)),
            x => Ok(x),
        };
        let position = finite(self.position, "position")?;
        if let Some(p) = position.filter(|p| ground && p.z < 0.0) {
            return Err(PatchError::BelowGround(p.z));
        }
        let orientation = match self.orientation {
            None => None,
            Some(q) => {
                let n = q.norm();
                if !n.is_finite() || (n - 1.0).abs() > NORM_TOLERANCE {
                    return Err(PatchError::Orientation(n));
                }
                Some(q / n)
            }
        };
        Ok(EntityPatch {
            position,
            orientation,
            velocity: finite(self.velocity, "velocity")?,
            angular_velocity: finite(self.angular_velocity, "angular velocity")?,
        })
    }

    /// `old` with this patch applied. Unset parts keep their world-frame values (a new
    /// orientation keeps the angular velocity in the world frame).
    pub fn apply(&self, old: &RigidBody) -> RigidBody {
        let q = self.orientation.unwrap_or(old.q);
        let w = match (self.angular_velocity, self.orientation) {
            (None, None) => old.w,
            (w, _) => rotate_inverse(&q, &w.unwrap_or_else(|| rotate(&old.q, &old.w))),
        };
        RigidBody {
            p: self.position.unwrap_or(old.p),
            q,
            v: self.velocity.unwrap_or(old.v),
            w,
        }
    }
}

impl Engine {
    /// Vehicle `v`'s state now, as the last tick left it.
    pub fn entity(&self, v: usize) -> Option<EntityView> {
        if !self.is_active(v) {
            return None;
        }
        Some(self.view(self.vehicles.get(v)?))
    }

    /// Vehicle `v`'s state once the events of `pending` (due at the next tick) are applied, as
    /// that tick will apply them: what a client that set or reset a vehicle between two ticks
    /// reads back. `None`: no such vehicle then (deleted, or never spawned).
    pub fn entity_after(&self, v: usize, pending: &Inputs) -> Option<EntityView> {
        if !pending.touch(v, self.vehicles.len()) {
            return self.entity(v);
        }
        let mut vehicle = self.vehicles.get(v).filter(|_| self.is_active(v)).cloned();
        let mut slots = self.vehicles.len();
        for e in &pending.events {
            self.preview(e, v, &mut slots, &mut vehicle);
        }
        vehicle.as_ref().map(|x| self.view(x))
    }

    fn view(&self, vehicle: &Vehicle) -> EntityView {
        let body = *vehicle.body();
        let (lin, ang) = vehicle.acceleration();
        EntityView {
            stamp: self.stamp(self.tick),
            angular_velocity: rotate(&body.q, &body.w),
            body,
            linear_acceleration: lin,
            angular_acceleration: ang,
        }
    }
}
