//! Validation rules for [`Config`], kept apart from parsing. Each rule names its key.

use super::Config;
use crate::dynamics::Airframe;
use crate::keypath::{Checker, Violations};
use crate::qos::Durability;

const P: &str = "quadsim.ros__parameters";

impl Config {
    /// Checks every rule and reports all that are broken.
    pub fn validate(&self) -> Result<(), Violations> {
        let mut c = Checker::default();
        let rate = self.check_rate(&mut c);
        self.check_model(&mut c, rate);
        self.initial_state.check(&mut c, &key("initial_state"));
        self.check_fleet(&mut c, P);
        self.check_command(&mut c);
        self.check_qos(&mut c);
        c.check(
            self.realtime.priority <= 99,
            key("realtime.priority"),
            format_args!("must be 0 (off) or 1..=99 (got {})", self.realtime.priority),
        );
        self.check_publish(&mut c, rate);
        self.check_record(&mut c);
        c.finish()
    }

    /// `rate_hz`; returns the rate the other rules use (1000 when `rate_hz` is unusable).
    fn check_rate(&self, c: &mut Checker) -> f64 {
        c.positive(&key("rate_hz"), self.rate_hz);
        c.check(
            self.rate_hz.is_nan() || self.rate_hz <= 100_000.0,
            key("rate_hz"),
            format_args!("must be <= 100000 (got {})", self.rate_hz),
        );
        if self.rate_hz.is_finite() && self.rate_hz > 0.0 {
            self.rate_hz
        } else {
            1000.0
        }
    }

    /// Gravity, the airframe, the motors, the rate controller's gains and the IMU.
    fn check_model(&self, c: &mut Checker, rate: f64) {
        c.non_negative(&key("gravity"), self.gravity);
        check_airframe(c, &key("airframe"), &self.airframe);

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
    }

    /// `command.*`: the watchdog's timeout and the limits.
    fn check_command(&self, c: &mut Checker) {
        let cmd = &self.command;
        c.positive(&key("command.timeout"), cmd.timeout);
        let l = &cmd.limits;
        c.positive(&key("command.limits.collective"), l.collective);
        c.positive(&key("command.limits.rate"), l.rate);
        c.positive(&key("command.limits.mixer"), l.mixer);
        c.positive(&key("command.limits.motor"), l.motor);
    }

    /// `qos.*`: depths, and no transient-local 1 kHz state writer.
    fn check_qos(&self, c: &mut Checker) {
        let q = &self.qos;
        for (name, qos) in [
            ("pose", &q.pose),
            ("twist", &q.twist),
            ("odom", &q.odom),
            ("imu", &q.imu),
            ("tf", &q.tf),
            ("clock", &q.clock),
            ("diagnostics", &q.diagnostics),
            ("cmd", &q.cmd),
        ] {
            c.check(
                qos.depth >= 1,
                key(&format!("qos.{name}.depth")),
                format_args!("must be >= 1 (got {})", qos.depth),
            );
        }
        for (name, qos) in [
            ("pose", &q.pose),
            ("twist", &q.twist),
            ("odom", &q.odom),
            ("imu", &q.imu),
        ] {
            c.check(
                qos.durability != Durability::TransientLocal,
                key(&format!("qos.{name}.durability")),
                "must be volatile: a transient-local 1 kHz writer keeps thousands of samples",
            );
        }
    }

    /// `publish.*`: the rates (at most `rate`), the markers and the queue.
    fn check_publish(&self, c: &mut Checker, rate: f64) {
        let p = &self.publish;
        for (name, hz) in [
            ("tf_rate_hz", p.tf_rate_hz),
            ("clock_rate_hz", p.clock_rate_hz),
            ("diagnostics_rate_hz", p.diagnostics_rate_hz),
        ] {
            c.positive(&key(&format!("publish.{name}")), hz);
        }
        c.check(
            p.markers_rate_hz == 0.0 || (p.markers_rate_hz > 0.0 && p.markers_rate_hz <= rate),
            key("publish.markers_rate_hz"),
            format_args!(
                "must be 0 (no markers) or positive and at most rate_hz = {rate} (got {})",
                p.markers_rate_hz
            ),
        );
        c.check(
            p.markers_trail >= 0.0 && p.markers_trail <= 3600.0,
            key("publish.markers_trail"),
            format_args!("must be 0 to 3600 seconds (got {})", p.markers_trail),
        );
        for (name, hz) in p.rate_hz.each() {
            let Some(hz) = hz else { continue };
            let k = key(&format!("publish.rate_hz.{name}"));
            c.positive(&k, hz);
            c.check(
                hz.is_nan() || hz <= rate,
                k,
                format_args!("must be at most rate_hz = {rate} (got {hz})"),
            );
        }
        c.check(
            p.queue_depth >= 1,
            key("publish.queue_depth"),
            format_args!("must be >= 1 (got {})", p.queue_depth),
        );
    }

    /// `record.*`.
    fn check_record(&self, c: &mut Checker) {
        let r = &self.record;
        c.check(!r.dir.is_empty(), key("record.dir"), "must not be empty");
        c.positive(&key("record.flush_interval"), r.flush_interval);
        c.check(
            r.flush_interval.is_nan() || r.flush_interval <= 0.25,
            key("record.flush_interval"),
            format_args!(
                "must be <= 0.25 s so that a crash loses at most 250 ms (got {})",
                r.flush_interval
            ),
        );
    }
}

/// `k` under the node's parameters.
fn key(k: &str) -> String {
    format!("{P}.{k}")
}

/// The rules of an airframe, keys under `prefix` (the fleet's own and each override).
pub(super) fn check_airframe(c: &mut Checker, prefix: &str, a: &Airframe) {
    let key = |k: &str| format!("{prefix}.{k}");
    c.positive(&key("mass"), a.mass);
    c.positive(&key("arm_length"), a.arm_length);
    c.positive(&key("drag_ratio"), a.drag_ratio);
    for (i, x) in a.inertia.iter().enumerate() {
        c.positive(&key(&format!("inertia[{i}]")), *x);
    }
    let [ix, iy, iz] = a.inertia;
    let tol = 1e-12 * (ix + iy + iz).abs();
    c.check(
        !(ix + iy < iz - tol || iy + iz < ix - tol || iz + ix < iy - tol),
        key("inertia"),
        format_args!(
            "principal moments must satisfy the triangle inequality (got {:?})",
            a.inertia
        ),
    );
    for (i, x) in a.linear_drag.iter().enumerate() {
        c.non_negative(&key(&format!("linear_drag[{i}]")), *x);
    }
}
