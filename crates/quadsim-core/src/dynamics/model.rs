//! The equations of motion, with parameters pre-inverted once.

use nalgebra::{Quaternion, Vector3, Vector4};

use super::state::{Derivative, VehicleDerivative};
use super::{Airframe, Integrator, RigidBody, Vehicle};

/// Rotates body-frame `v` into the world frame by unit `q` (the seed's `rot_vec_by_quat`).
#[inline(always)]
pub fn rotate(q: &Quaternion<f64>, v: &Vector3<f64>) -> Vector3<f64> {
    let u = q.imag();
    let t = 2.0 * u.cross(v);
    v + t * q.w + u.cross(&t)
}

/// Rotates world-frame `v` into the body frame by unit `q` (rotation by `q⁻¹`).
#[inline(always)]
pub fn rotate_inverse(q: &Quaternion<f64>, v: &Vector3<f64>) -> Vector3<f64> {
    let u = -q.imag();
    let t = 2.0 * u.cross(v);
    v + t * q.w + u.cross(&t)
}

/// The seed's equations of motion for one airframe under gravity `g`.
#[derive(Clone, Debug, PartialEq)]
pub struct Model {
    pub airframe: Airframe,
    pub gravity: f64,
    /// Motor time constant [s]; 0 means thrust follows its command instantly.
    pub motor_time_constant: f64,
    inertia: Vector3<f64>,
    inv_inertia: Vector3<f64>,
    inv_mass: f64,
    inv_drag_ratio: f64,
    drag: Option<Vector3<f64>>,
}

impl Model {
    /// The parameters must already be validated (positive mass and inertia, k > 0).
    pub fn new(airframe: Airframe, gravity: f64, motor_time_constant: f64) -> Self {
        let inertia = Vector3::from(airframe.inertia);
        let d = Vector3::from(airframe.linear_drag);
        Model {
            inv_inertia: inertia.map(|i| 1.0 / i),
            inertia,
            inv_mass: 1.0 / airframe.mass,
            inv_drag_ratio: 1.0 / airframe.drag_ratio,
            drag: (d != Vector3::zeros()).then_some(d),
            airframe,
            gravity,
            motor_time_constant,
        }
    }

    pub fn has_motor_lag(&self) -> bool {
        self.motor_time_constant > 0.0
    }

    pub fn inertia(&self) -> &Vector3<f64> {
        &self.inertia
    }

    /// Total thrust ΣF [N] and body torque τ [N·m] of four motor thrusts (the "+" layout).
    #[inline]
    pub fn wrench(&self, f: &Vector4<f64>) -> (f64, Vector3<f64>) {
        let l = self.airframe.arm_length;
        let torque = Vector3::new(
            l * (f[1] - f[3]),
            l * (f[2] - f[0]),
            (f[0] - f[1] + f[2] - f[3]) * self.inv_drag_ratio,
        );
        (f.sum(), torque)
    }

    /// Non-gravitational acceleration in the body frame [m/s²]: thrust and drag over mass.
    /// This is what an accelerometer measures in free flight (REP-145 specific force).
    #[inline(always)]
    pub fn specific_force_body(&self, body: &RigidBody, thrust: f64) -> Vector3<f64> {
        let mut f = Vector3::new(0.0, 0.0, thrust * self.inv_mass);
        if let Some(d) = &self.drag {
            let v_body = rotate_inverse(&body.q, &body.v);
            f -= d.component_mul(&v_body) * self.inv_mass;
        }
        f
    }

    /// `ẋ` of the rigid body under total thrust [N] and body torque [N·m].
    #[inline(always)]
    pub fn body_derivative(&self, b: &RigidBody, thrust: f64, torque: &Vector3<f64>) -> Derivative {
        let q = &b.q;
        let mut v_dot = match &self.drag {
            // R(q)·[0, 0, c] is c times R's third column.
            None => {
                let c = thrust * self.inv_mass;
                Vector3::new(
                    2.0 * (q.i * q.k + q.w * q.j),
                    2.0 * (q.j * q.k - q.w * q.i),
                    1.0 - 2.0 * (q.i * q.i + q.j * q.j),
                ) * c
            }
            Some(_) => rotate(q, &self.specific_force_body(b, thrust)),
        };
        v_dot.z -= self.gravity;
        let iw = self.inertia.component_mul(&b.w);
        let w_dot = (torque - b.w.cross(&iw)).component_mul(&self.inv_inertia);
        Derivative {
            p: b.v,
            q: q * Quaternion::from_imag(b.w) * 0.5,
            v: v_dot,
            w: w_dot,
        }
    }

    /// `ẋ` of the vehicle with lagging motors, commanded to `motor_cmd` [N].
    #[inline(always)]
    pub fn vehicle_derivative(&self, x: &Vehicle, motor_cmd: &Vector4<f64>) -> VehicleDerivative {
        let (thrust, torque) = self.wrench(&x.motors);
        VehicleDerivative {
            body: self.body_derivative(&x.body, thrust, &torque),
            motors: (motor_cmd - x.motors) / self.motor_time_constant,
        }
    }

    /// Advances `x` by `dt` seconds under motor commands `cmd` [N], held over the step, then
    /// renormalizes the quaternion. Without motor lag the thrusts equal the commands throughout.
    #[inline(always)]
    pub fn step(
        &self,
        x: &Vehicle,
        cmd: &Vector4<f64>,
        dt: f64,
        integrator: Integrator,
    ) -> Vehicle {
        let mut next = if self.has_motor_lag() {
            integrator.advance(x, dt, |v| self.vehicle_derivative(v, cmd))
        } else {
            let (thrust, torque) = self.wrench(cmd);
            Vehicle {
                body: integrator.advance(&x.body, dt, |b| self.body_derivative(b, thrust, &torque)),
                motors: *cmd,
            }
        };
        next.body.q = next.body.q.normalize();
        next
    }

    /// World-frame angular momentum `R(q) I ω` [kg·m²/s].
    pub fn angular_momentum_world(&self, b: &RigidBody) -> Vector3<f64> {
        rotate(&b.q, &self.inertia.component_mul(&b.w))
    }

    /// Rotational kinetic energy `½ ωᵀ I ω` [J].
    pub fn rotational_energy(&self, b: &RigidBody) -> f64 {
        0.5 * b.w.dot(&self.inertia.component_mul(&b.w))
    }
}
