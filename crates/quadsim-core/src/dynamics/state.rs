//! The integrated states and their time derivatives.

use nalgebra::{Quaternion, Vector3, Vector4};

/// The seed's 13-number rigid-body state.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RigidBody {
    /// Position of the centre of mass in the world frame (ENU) [m].
    pub p: Vector3<f64>,
    /// Attitude, rotating body (FLU) coordinates into world coordinates; unit norm.
    pub q: Quaternion<f64>,
    /// Velocity in the world frame [m/s].
    pub v: Vector3<f64>,
    /// Angular velocity in the body frame [rad/s].
    pub w: Vector3<f64>,
}

impl RigidBody {
    /// Level and at rest at `p`.
    pub fn at_rest(p: Vector3<f64>) -> Self {
        RigidBody {
            p,
            q: Quaternion::identity(),
            v: Vector3::zeros(),
            w: Vector3::zeros(),
        }
    }

    /// `[px, py, pz, qw, qx, qy, qz, vx, vy, vz, ωx, ωy, ωz]`, the seed's layout.
    pub fn to_array(&self) -> [f64; 13] {
        let (p, q, v, w) = (&self.p, &self.q, &self.v, &self.w);
        [
            p.x, p.y, p.z, q.w, q.i, q.j, q.k, v.x, v.y, v.z, w.x, w.y, w.z,
        ]
    }

    pub fn is_finite(&self) -> bool {
        self.to_array().iter().all(|x| x.is_finite())
    }
}

/// `ẋ` of a [`RigidBody`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Derivative {
    pub p: Vector3<f64>,
    pub q: Quaternion<f64>,
    pub v: Vector3<f64>,
    pub w: Vector3<f64>,
}

/// The rigid body plus the actual motor thrusts [N], integrated together when motors lag.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Vehicle {
    pub body: RigidBody,
    pub motors: Vector4<f64>,
}

/// `ẋ` of a [`Vehicle`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct VehicleDerivative {
    pub body: Derivative,
    pub motors: Vector4<f64>,
}

/// A state a fixed-step integrator can advance: `x + h·ẋ`, and RK4's weighted mean of slopes.
pub trait OdeState: Copy {
    type D: Copy;
    fn add_scaled(&self, h: f64, d: &Self::D) -> Self;
    /// `(a + 2b + 2c + d) / 6`.
    fn rk4_mean(a: &Self::D, b: &Self::D, c: &Self::D, d: &Self::D) -> Self::D;
}

impl OdeState for RigidBody {
    type D = Derivative;

    #[inline(always)]
    fn add_scaled(&self, h: f64, d: &Derivative) -> Self {
        RigidBody {
            p: self.p + d.p * h,
            q: self.q + d.q * h,
            v: self.v + d.v * h,
            w: self.w + d.w * h,
        }
    }

    #[inline(always)]
    fn rk4_mean(a: &Derivative, b: &Derivative, c: &Derivative, d: &Derivative) -> Derivative {
        Derivative {
            p: (a.p + (b.p + c.p) * 2.0 + d.p) / 6.0,
            q: (a.q + (b.q + c.q) * 2.0 + d.q) / 6.0,
            v: (a.v + (b.v + c.v) * 2.0 + d.v) / 6.0,
            w: (a.w + (b.w + c.w) * 2.0 + d.w) / 6.0,
        }
    }
}

impl OdeState for Vehicle {
    type D = VehicleDerivative;

    #[inline(always)]
    fn add_scaled(&self, h: f64, d: &VehicleDerivative) -> Self {
        Vehicle {
            body: self.body.add_scaled(h, &d.body),
            motors: self.motors + d.motors * h,
        }
    }

    #[inline(always)]
    fn rk4_mean(
        a: &VehicleDerivative,
        b: &VehicleDerivative,
        c: &VehicleDerivative,
        d: &VehicleDerivative,
    ) -> VehicleDerivative {
        VehicleDerivative {
            body: RigidBody::rk4_mean(&a.body, &b.body, &c.body, &d.body),
            motors: (a.motors + (b.motors + c.motors) * 2.0 + d.motors) / 6.0,
        }
    }
}
