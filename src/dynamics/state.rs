//! The integrated state and its time derivative.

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

/// What the integrator advances: the rigid body plus the actual motor thrusts [N].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Vehicle {
    pub body: RigidBody,
    pub motors: Vector4<f64>,
}

/// `ẋ` for a [`Vehicle`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Derivative {
    pub p: Vector3<f64>,
    pub q: Quaternion<f64>,
    pub v: Vector3<f64>,
    pub w: Vector3<f64>,
    pub motors: Vector4<f64>,
}

impl Vehicle {
    /// `self + h · d`, component-wise (no renormalization).
    #[inline]
    pub fn add_scaled(&self, h: f64, d: &Derivative) -> Vehicle {
        Vehicle {
            body: RigidBody {
                p: self.body.p + d.p * h,
                q: self.body.q + d.q * h,
                v: self.body.v + d.v * h,
                w: self.body.w + d.w * h,
            },
            motors: self.motors + d.motors * h,
        }
    }
}

impl Derivative {
    /// `(a + 2b + 2c + d) / 6`, the RK4 weighting.
    #[inline]
    pub fn rk4_mean(a: &Self, b: &Self, c: &Self, d: &Self) -> Self {
        let m = |a, b, c, d| (a + (b + c) * 2.0 + d) / 6.0;
        Derivative {
            p: m(a.p, b.p, c.p, d.p),
            q: (a.q + (b.q + c.q) * 2.0 + d.q) / 6.0,
            v: m(a.v, b.v, c.v, d.v),
            w: m(a.w, b.w, c.w, d.w),
            motors: (a.motors + (b.motors + c.motors) * 2.0 + d.motors) / 6.0,
        }
    }
}
