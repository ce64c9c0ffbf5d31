//! Physical parameters of the airframe, with the seed's values as defaults.

use serde::{Deserialize, Serialize};

/// The vehicle's physical parameters (config key `airframe`). Defaults are the seed's, plus a
/// small rotor drag that the seed leaves out.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Airframe {
    /// Mass `m` [kg]. Default 0.8.
    pub mass: f64,
    /// Arm length `ℓ`, centre to rotor [m]. Default 0.5.
    pub arm_length: f64,
    /// The seed's thrust/drag ratio `k`: each rotor's drag torque is `Fᵢ/k` [N·m per N]. Default 100.
    pub drag_ratio: f64,
    /// Principal moments of inertia `diag(Ixx, Iyy, Izz)` [kg·m²]. Default [0.001, 0.001, 0.002].
    pub inertia: [f64; 3],
    /// Body-frame linear (rotor) drag coefficients `D` [N·s/m]; force = −D ⊙ v_body.
    /// Default [0.05, 0.05, 0.1]; the seed has none.
    pub linear_drag: [f64; 3],
}

impl Default for Airframe {
    fn default() -> Self {
        Airframe {
            mass: 0.8,
            arm_length: 0.5,
            drag_ratio: 100.0,
            inertia: [0.001, 0.001, 0.002],
            linear_drag: [0.05, 0.05, 0.1],
        }
    }
}
