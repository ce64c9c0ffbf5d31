//! One vehicle of the engine: its simulator, its watchdog, and the outputs of its current tick.

use super::VehicleSpec;
use crate::config::Config;
use crate::convert::StateMessages;
use crate::failsafe::{FailsafeEvent, Watchdog};
use crate::msg::{Header, Transform, TransformStamped};
use crate::sensors::Imu;
use crate::sim::{Guarded, NonFinitePolicy, Outputs, SimParams, Simulator};
use crate::time::SimTime;

/// What a step did.
pub(super) enum Stepped {
    Finite,
    /// Non-finite: back at the initial state (its outputs are the current ones).
    Reset,
    /// Non-finite under `stop`: the outputs are those of the last finite tick.
    Stopped,
}

/// What one vehicle counted (its /diagnostics status in a fleet).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub(super) struct VehicleCounts {
    pub(super) accepted: u64,
    pub(super) rejected: u64,
    pub(super) failsafe_engaged: u64,
}

#[derive(Clone)]
pub(super) struct Vehicle {
    sim: Simulator,
    pub(super) watchdog: Watchdog,
    pub(super) counts: VehicleCounts,
    last: Outputs,
}

/// Vehicle `v`'s /tf entry (its body frame in its world frame), stamped when published.
pub(super) fn transform(v: &VehicleSpec) -> TransformStamped {
    TransformStamped {
        header: Header {
            stamp: Default::default(),
            frame_id: v.world_frame.clone(),
        },
        child_frame_id: v.body_frame.clone(),
        transform: Transform::default(),
    }
}

/// Vehicle `spec`'s messages: its frames, the IMU covariance of `config` at tick `dt`.
pub(super) fn messages(spec: &VehicleSpec, config: &Config, dt: f64) -> StateMessages {
    let (gs, as_) = Imu::new(config.imu.clone()).noise_std(dt);
    StateMessages::framed(gs * gs, as_ * as_, &spec.world_frame, &spec.body_frame)
}

impl Vehicle {
    /// Vehicle `spec` under `config` (with the spec's seed and airframe), watched by `w`.
    pub(super) fn of(spec: &VehicleSpec, config: &Config, w: Watchdog) -> Self {
        let mut params = config.sim_params();
        params.seed = spec.seed;
        params.airframe = spec.airframe.clone();
        Vehicle::new(params, spec.initial, w)
    }

    pub(super) fn new(params: SimParams, initial: crate::dynamics::RigidBody, w: Watchdog) -> Self {
        let sim = Simulator::new(params, initial);
        // Until `start` observes tick 0 (observing draws IMU noise: once, there).
        let last = Outputs {
            body: initial,
            imu: crate::sensors::ImuSample {
                gyro: initial.w,
                accel: nalgebra::Vector3::zeros(),
            },
            motors: nalgebra::Vector4::zeros(),
            motor_cmd: nalgebra::Vector4::zeros(),
            saturated: Default::default(),
            landed: sim.landed(),
        };
        Vehicle {
            sim,
            watchdog: w,
            counts: VehicleCounts::default(),
            last,
        }
    }

    /// Tick 0: the command in force after tick 0's commands; motors spun up at it when `spin`.
    pub(super) fn start(&mut self, t: SimTime, spin: bool, dt: f64) -> Outputs {
        let cmd = self.watchdog.active(t).0;
        if spin {
            self.sim.spin_up(&cmd);
        }
        self.last = self.sim.observe(&cmd, dt);
        self.last
    }

    pub(super) fn engaged(&self) -> bool {
        self.watchdog.engaged()
    }

    pub(super) fn arm_length(&self) -> f64 {
        self.sim.params().airframe.arm_length
    }

    pub(super) fn last(&self) -> &Outputs {
        &self.last
    }

    /// The simulator's current body (after a teleport, ahead of `last`).
    pub(super) fn body(&self) -> &crate::dynamics::RigidBody {
        &self.sim.vehicle().body
    }

    pub(super) fn set_body(&mut self, body: crate::dynamics::RigidBody) {
        self.sim.set_body(body);
    }

    pub(super) fn acceleration(&self) -> (nalgebra::Vector3<f64>, nalgebra::Vector3<f64>) {
        self.sim.acceleration()
    }

    /// A parameter change: the watchdog's timeout and action, the IMU's noise.
    pub(super) fn retune(&mut self, config: &crate::config::Config) {
        let c = &config.command;
        let timeout = SimTime::from_secs_f64(c.timeout).unwrap_or(SimTime::ZERO);
        self.watchdog.retune(timeout, c.failsafe);
        self.sim.set_imu(config.imu.clone());
    }

    /// Back to the initial state, motors turning at the initial command (as at start-up).
    pub(super) fn reset(&mut self) {
        self.sim.reset();
        self.sim.spin_up(&self.watchdog.initial());
    }

    /// One step under the watchdog's command at sim time `t`, and the failsafe event if it
    /// engaged now.
    pub(super) fn step(
        &mut self,
        t: SimTime,
        dt: f64,
        policy: NonFinitePolicy,
    ) -> (Stepped, Option<FailsafeEvent>) {
        let (cmd, ev) = self.watchdog.active(t);
        let stepped = match self.sim.step_guarded(&cmd, dt, policy) {
            Guarded::Finite(out) => {
                self.last = out;
                Stepped::Finite
            }
            Guarded::Reset(out) => {
                self.last = out;
                Stepped::Reset
            }
            Guarded::Stopped => Stepped::Stopped,
        };
        (stepped, ev)
    }
}
