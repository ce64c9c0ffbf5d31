//! Fixed-step integrators: the seed's explicit Euler and classic RK4, generic over the state.
//! [`Model::step`] renormalizes the quaternion after either.
//!
//! [`Model::step`]: super::Model::step

use serde::{Deserialize, Serialize};

use super::state::OdeState;

/// Config key `integrator`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Integrator {
    /// `x ← x + f(x)·dt`, then normalize q: exactly the seed's loop.
    Euler,
    /// Classic 4th-order Runge–Kutta, then normalize q. The default.
    Rk4,
}

impl Integrator {
    /// Advances `x` by `dt` along `f`.
    #[inline(always)]
    pub fn advance<S: OdeState>(self, x: &S, dt: f64, f: impl Fn(&S) -> S::D) -> S {
        match self {
            Integrator::Euler => x.add_scaled(dt, &f(x)),
            Integrator::Rk4 => {
                let k1 = f(x);
                let k2 = f(&x.add_scaled(0.5 * dt, &k1));
                let k3 = f(&x.add_scaled(0.5 * dt, &k2));
                let k4 = f(&x.add_scaled(dt, &k3));
                x.add_scaled(dt, &S::rk4_mean(&k1, &k2, &k3, &k4))
            }
        }
    }
}
