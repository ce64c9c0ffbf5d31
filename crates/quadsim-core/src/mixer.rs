//! The seed's "+" mixer, its exact inverse, and per-motor saturation.
//!
//! ```text
//! Ft = u_c m / 4
//! F1 = Ft − u_q/2ℓ + u_r/4k      motor 1: front (+x')   spins so its drag torque is +z'
//! F2 = Ft + u_p/2ℓ − u_r/4k      motor 2: left  (+y')                         −z'
//! F3 = Ft + u_q/2ℓ + u_r/4k      motor 3: back  (−x')                         +z'
//! F4 = Ft − u_p/2ℓ − u_r/4k      motor 4: right (−y')                         −z'
//! ```
//! Through the dynamics this gives ΣF = u_c·m, roll torque = u_p, pitch torque = u_q [N·m] and
//! yaw torque = u_r / k² [N·m] (the seed's scaling, kept as is).

use nalgebra::{Vector3, Vector4};
use serde::{Deserialize, Serialize};

/// Mixer inputs `[u_c (m/s²), u_p (N·m), u_q (N·m), u_r (N·m·k²)]`.
pub type MixerInputs = [f64; 4];

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Mixer {
    mass: f64,
    arm_length: f64,
    drag_ratio: f64,
}

impl Mixer {
    pub fn new(mass: f64, arm_length: f64, drag_ratio: f64) -> Self {
        Mixer {
            mass,
            arm_length,
            drag_ratio,
        }
    }

    /// Motor thrusts [N] for mixer inputs, exactly the seed's formula.
    #[inline]
    pub fn mix(&self, u: &MixerInputs) -> Vector4<f64> {
        let [u_c, u_p, u_q, u_r] = *u;
        let (l, k) = (self.arm_length, self.drag_ratio);
        let ft = u_c * self.mass / 4.0;
        Vector4::new(
            ft - u_q / (2.0 * l) + u_r / (4.0 * k),
            ft + u_p / (2.0 * l) - u_r / (4.0 * k),
            ft + u_q / (2.0 * l) + u_r / (4.0 * k),
            ft - u_p / (2.0 * l) - u_r / (4.0 * k),
        )
    }

    /// The inverse of [`Mixer::mix`]: the inputs that give these thrusts.
    pub fn unmix(&self, f: &Vector4<f64>) -> MixerInputs {
        let (l, k) = (self.arm_length, self.drag_ratio);
        [
            f.sum() / self.mass,
            l * (f[1] - f[3]),
            l * (f[2] - f[0]),
            k * (f[0] - f[1] + f[2] - f[3]),
        ]
    }

    /// Mixer inputs that produce collective `u_c` [m/s²] and body torque `tau` [N·m].
    #[inline]
    pub fn inputs_for(&self, u_c: f64, tau: &Vector3<f64>) -> MixerInputs {
        let k = self.drag_ratio;
        [u_c, tau.x, tau.y, tau.z * k * k]
    }
}

/// Per-motor thrust limits (config key `motors`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MotorParams {
    /// Clamp each motor's commanded thrust to `[thrust_min, thrust_max]`. Default true.
    pub saturation: bool,
    /// Lowest thrust a motor gives [N]. Default 0 (rotors do not push down).
    pub thrust_min: f64,
    /// Highest thrust a motor gives [N]. Default 4.0 (thrust/weight ≈ 2 for the seed airframe).
    pub thrust_max: f64,
    /// First-order lag from commanded to actual thrust [s]; 0 = instant. Default 0.01.
    pub time_constant: f64,
}

impl Default for MotorParams {
    fn default() -> Self {
        MotorParams {
            saturation: true,
            thrust_min: 0.0,
            thrust_max: 4.0,
            time_constant: 0.01,
        }
    }
}

/// Which motors a saturation clamped: bit i set for motor i+1.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Saturated(pub u8);

impl Saturated {
    pub fn any(self) -> bool {
        self.0 != 0
    }
    pub fn motor(self, i: usize) -> bool {
        self.0 & (1 << i) != 0
    }
}

impl MotorParams {
    /// Clamps each thrust to the limits (when saturation is on) and reports which were clamped.
    #[inline]
    pub fn saturate(&self, f: &Vector4<f64>) -> (Vector4<f64>, Saturated) {
        if !self.saturation {
            return (*f, Saturated(0));
        }
        let mut out = *f;
        let mut bits = 0u8;
        for i in 0..4 {
            let c = f[i].clamp(self.thrust_min, self.thrust_max);
            if c != f[i] {
                bits |= 1 << i;
            }
            out[i] = c;
        }
        (out, Saturated(bits))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn seed() -> Mixer {
        Mixer::new(0.8, 0.5, 100.0)
    }

    #[test]
    fn hover_command_splits_weight_evenly() {
        let f = seed().mix(&[9.81, 0.0, 0.0, 0.0]);
        for i in 0..4 {
            assert!((f[i] - 0.8 * 9.81 / 4.0).abs() < 1e-15);
        }
    }

    #[test]
    fn mixer_matches_the_seed_formula_term_by_term() {
        // u_q raises F3 and lowers F1; u_p raises F2, lowers F4; u_r raises 1 and 3.
        let m = seed();
        let f = m.mix(&[0.0, 1.0, 0.0, 0.0]);
        assert_eq!([f[0], f[1], f[2], f[3]], [0.0, 1.0, 0.0, -1.0]);
        let f = m.mix(&[0.0, 0.0, 1.0, 0.0]);
        assert_eq!([f[0], f[1], f[2], f[3]], [-1.0, 0.0, 1.0, 0.0]);
        let f = m.mix(&[0.0, 0.0, 0.0, 4.0]);
        assert_eq!([f[0], f[1], f[2], f[3]], [0.01, -0.01, 0.01, -0.01]);
    }

    #[test]
    fn saturation_clamps_each_motor_and_reports_it() {
        let p = MotorParams::default();
        let (f, s) = p.saturate(&Vector4::new(-1.0, 2.0, 9.0, 4.0));
        assert_eq!([f[0], f[1], f[2], f[3]], [0.0, 2.0, 4.0, 4.0]);
        assert!(s.any() && s.motor(0) && !s.motor(1) && s.motor(2) && !s.motor(3));
        let off = MotorParams {
            saturation: false,
            ..p
        };
        assert_eq!(
            off.saturate(&Vector4::new(-1.0, 2.0, 9.0, 4.0)).1,
            Saturated(0)
        );
    }

    proptest! {
        #[test]
        fn allocation_round_trips(
            mass in 0.05f64..20.0, l in 0.02f64..2.0, k in 1.0f64..500.0,
            f1 in 0.0f64..10.0, f2 in 0.0f64..10.0, f3 in 0.0f64..10.0, f4 in 0.0f64..10.0,
        ) {
            let m = Mixer::new(mass, l, k);
            let f = Vector4::new(f1, f2, f3, f4);
            let back = m.mix(&m.unmix(&f));
            prop_assert!((back - f).amax() <= 1e-9 * (1.0 + f.amax() * k));
            // And inputs → forces → inputs.
            let u = m.unmix(&f);
            let u2 = m.unmix(&m.mix(&u));
            for i in 0..4 {
                prop_assert!((u[i] - u2[i]).abs() <= 1e-9 * (1.0 + u[i].abs()));
            }
        }

        #[test]
        fn unsaturated_forces_pass_through_unchanged(
            f1 in 0.0f64..4.0, f2 in 0.0f64..4.0, f3 in 0.0f64..4.0, f4 in 0.0f64..4.0,
        ) {
            let f = Vector4::new(f1, f2, f3, f4);
            let (out, s) = MotorParams::default().saturate(&f);
            prop_assert_eq!(out, f);
            prop_assert!(!s.any());
        }
    }
}
