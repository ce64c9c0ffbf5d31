//! Validation rules for [`Config`], kept apart from parsing. Each rule names its key.

use super::Config;
use crate::yaml::{Checker, Violations};

const P: &str = "quadsim.ros__parameters";

impl Config {
    /// Checks every rule and reports all that are broken.
    pub fn validate(&self) -> Result<(), Violations> {
        let mut c = Checker::default();
        let key = |k: &str| format!("{P}.{k}");

        c.positive(&key("rate_hz"), self.rate_hz);
        c.check(
            self.rate_hz.is_nan() || self.rate_hz <= 100_000.0,
            key("rate_hz"),
            format_args!("must be <= 100000 (got {})", self.rate_hz),
        );
        let rate = if self.rate_hz.is_finite() && self.rate_hz > 0.0 {
            self.rate_hz
        } else {
            1000.0
        };
        c.non_negative(&key("gravity"), self.gravity);

        let a = &self.airframe;
        c.positive(&key("airframe.mass"), a.mass);
        c.positive(&key("airframe.arm_length"), a.arm_length);
        c.positive(&key("airframe.drag_ratio"), a.drag_ratio);
        for (i, x) in a.inertia.iter().enumerate() {
            c.positive(&key(&format!("airframe.inertia[{i}]")), *x);
        }
        let [ix, iy, iz] = a.inertia;
        let tol = 1e-12 * (ix + iy + iz).abs();
        c.check(
            !(ix + iy < iz - tol || iy + iz < ix - tol || iz + ix < iy - tol),
            key("airframe.inertia"),
            format_args!(
                "principal moments must satisfy the triangle inequality (got {:?})",
                a.inertia
            ),
        );
        for (i, x) in a.linear_drag.iter().enumerate() {
            c.non_negative(&key(&format!("airframe.linear_drag[{i}]")), *x);
        }

        let m = &self.motors;
        let lo = c.finite(&key("motors.thrust_min"), m.thrust_min);
        let hi = c.finite(&key("motors.thrust_max"), m.thrust_max);
        if lo && hi {
            c.check(
                m.thrust_min < m.thrust_max,
                key("motors.thrust_max"),
                format_args!(
                    "must be greater than motors.thrust_min (got {} <= {})",
                    m.thrust_max, m.thrust_min
                ),
            );
        }
        c.non_negative(&key("motors.time_constant"), m.time_constant);
        c.check(
            !(m.time_constant > 0.0 && m.time_constant < 1.0 / rate),
            key("motors.time_constant"),
            format_args!(
                "must be 0 (no lag) or at least one tick, 1/rate_hz = {} s (got {})",
                1.0 / rate,
                m.time_constant
            ),
        );

        for (i, g) in self.rate_controller.gains.iter().enumerate() {
            let k = key(&format!("rate_controller.gains[{i}]"));
            c.positive(&k, *g);
            c.check(
                g.is_nan() || *g < rate,
                k,
                format_args!("must be below rate_hz = {rate} 1/s to stay stable (got {g})"),
            );
        }

        let imu = &self.imu;
        c.non_negative(&key("imu.gyro_noise_density"), imu.gyro_noise_density);
        c.non_negative(&key("imu.gyro_bias_random_walk"), imu.gyro_bias_random_walk);
        c.non_negative(&key("imu.accel_noise_density"), imu.accel_noise_density);
        c.non_negative(
            &key("imu.accel_bias_random_walk"),
            imu.accel_bias_random_walk,
        );
        c.finish()
    }
}
