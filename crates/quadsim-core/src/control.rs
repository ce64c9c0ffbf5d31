//! Body-rate controller for `MODE_RATES` (Flightmare/Agilicious form):
//! `τ = I·K·(ω_cmd − ω) + ω × Iω`.
//!
//! With instant motors the closed loop is exactly `ω̇ = K (ω_cmd − ω)`: first order, time constant
//! `1/K` per axis, no steady-state error. A motor lag `τ_m` adds a second, faster pole.

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

/// Config key `rate_controller`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RateControllerParams {
    /// Proportional gains `K` per body axis [1/s]; the closed-loop time constant is `1/K`.
    /// Default [20, 20, 10] (50 ms roll/pitch, 100 ms yaw).
    pub gains: [f64; 3],
}

impl Default for RateControllerParams {
    fn default() -> Self {
        RateControllerParams {
            gains: [20.0, 20.0, 10.0],
        }
    }
}

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RateController {
    gains: Vector3<f64>,
    inertia: Vector3<f64>,
}

impl RateController {
    pub fn new(params: &RateControllerParams, inertia: Vector3<f64>) -> Self {
        RateController {
            gains: Vector3::from(params.gains),
            inertia,
        }
    }

    /// Body torque [N·m] that drives body rates `w` toward `w_cmd` [rad/s].
    #[inline]
    pub fn torque(&self, w_cmd: &Vector3<f64>, w: &Vector3<f64>) -> Vector3<f64> {
        let iw = self.inertia.component_mul(w);
        self.inertia
            .component_mul(&self.gains.component_mul(&(w_cmd - w)))
            + w.cross(&iw)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn torque_is_zero_on_target_without_gyroscopic_coupling() {
        let c = RateController::new(
            &RateControllerParams::default(),
            Vector3::new(1.0, 1.0, 2.0),
        );
        let w = Vector3::new(0.0, 0.0, 3.0);
        assert_eq!(c.torque(&w, &w), Vector3::zeros());
    }

    #[test]
    fn torque_cancels_gyroscopic_term() {
        let i = Vector3::new(1.0, 2.0, 3.0);
        let c = RateController::new(&RateControllerParams::default(), i);
        let w = Vector3::new(1.0, 2.0, 3.0);
        assert_eq!(c.torque(&w, &w), w.cross(&i.component_mul(&w)));
    }
}
