//! Fixed-step integrators: the seed's explicit Euler and classic RK4, both followed by
//! quaternion renormalization.

use nalgebra::Vector4;
use serde::{Deserialize, Serialize};

use super::{Derivative, Model, Vehicle};

/// Config key `integrator`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Integrator {
    /// `x ← x + f(x)·dt`, then normalize q: exactly the seed's loop.
    Euler,
    /// Classic 4th-order Runge–Kutta, then normalize q. The default.
    Rk4,
}

impl Model {
    /// Advances `x` by `dt` seconds under motor commands `cmd` (held over the step).
    ///
    /// Without motor lag the actual thrusts equal the commands for the whole step.
    #[inline]
    pub fn step(
        &self,
        x: &Vehicle,
        cmd: &Vector4<f64>,
        dt: f64,
        integrator: Integrator,
    ) -> Vehicle {
        let mut x0 = *x;
        if !self.has_motor_lag() {
            x0.motors = *cmd;
        }
        let mut next = match integrator {
            Integrator::Euler => x0.add_scaled(dt, &self.derivative(&x0, cmd)),
            Integrator::Rk4 => {
                let k1 = self.derivative(&x0, cmd);
                let k2 = self.derivative(&x0.add_scaled(0.5 * dt, &k1), cmd);
                let k3 = self.derivative(&x0.add_scaled(0.5 * dt, &k2), cmd);
                let k4 = self.derivative(&x0.add_scaled(dt, &k3), cmd);
                x0.add_scaled(dt, &Derivative::rk4_mean(&k1, &k2, &k3, &k4))
            }
        };
        next.body.q = next.body.q.normalize();
        next
    }
}
