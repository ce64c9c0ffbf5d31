//! `Simulator::step(command, dt)`: the whole vehicle (command → controller → mixer → motors →
//! dynamics → ground → IMU) in one pure, infallible call. Owns the seeded RNG; never reads a
//! clock, never does I/O.

use nalgebra::{Quaternion, Vector3, Vector4};
use rand::SeedableRng;
use rand_pcg::Pcg64Mcg;

use crate::command::{Command, Mode};
use crate::control::{RateController, RateControllerParams};
use crate::dynamics::{Airframe, Integrator, Model, RigidBody, Vehicle};
use crate::mixer::{Mixer, MotorParams, Saturated};
use crate::sensors::{Imu, ImuParams, ImuSample};

/// Everything the simulator needs, already validated.
#[derive(Clone, Debug, PartialEq)]
pub struct SimParams {
    pub integrator: Integrator,
    /// Gravity [m/s²].
    pub gravity: f64,
    pub airframe: Airframe,
    pub motors: MotorParams,
    /// A ground plane at z = 0 that the vehicle rests on.
    pub ground: bool,
    pub rate_controller: RateControllerParams,
    pub imu: ImuParams,
    /// Seed of the simulator's only random source (IMU noise).
    pub seed: u64,
}

/// What one step produces.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Outputs {
    pub body: RigidBody,
    pub imu: ImuSample,
    /// Actual motor thrusts [N].
    pub motors: Vector4<f64>,
    /// Saturated motor thrust commands [N].
    pub motor_cmd: Vector4<f64>,
    pub saturated: Saturated,
    /// Resting on the ground.
    pub landed: bool,
}

impl Outputs {
    /// Whether every number of the state, the IMU sample and the motors is finite.
    pub fn is_finite(&self) -> bool {
        self.body.is_finite()
            && self
                .imu
                .gyro
                .iter()
                .chain(self.imu.accel.iter())
                .all(|x| x.is_finite())
            && self
                .motors
                .iter()
                .chain(self.motor_cmd.iter())
                .all(|x| x.is_finite())
    }
}

/// What a run does when a step produces a non-finite state (config key `on_non_finite`).
/// The bad state is never published or recorded either way.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum NonFinitePolicy {
    /// Put the vehicle back at its initial state and go on (counted and reported).
    Reset,
    /// End the run at the last finite state and exit non-zero.
    Stop,
}

/// What [`Simulator::step_guarded`] did.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Guarded {
    /// The step's outputs, all finite.
    Finite(Outputs),
    /// The step was not finite; the vehicle is back at its initial state (these outputs).
    Reset(Outputs),
    /// The step was not finite and `policy` was `stop`: nothing to publish.
    Stopped,
}

#[derive(Clone, Debug)]
pub struct Simulator {
    params: SimParams,
    model: Model,
    mixer: Mixer,
    controller: RateController,
    imu: Imu,
    rng: Pcg64Mcg,
    initial: RigidBody,
    vehicle: Vehicle,
    landed: bool,
}

/// Level attitude with the same heading as `q` (how a vehicle sits on flat ground).
fn yaw_only(q: &Quaternion<f64>) -> Quaternion<f64> {
    let yaw = (2.0 * (q.w * q.k + q.i * q.j)).atan2(1.0 - 2.0 * (q.j * q.j + q.k * q.k));
    Quaternion::new((0.5 * yaw).cos(), 0.0, 0.0, (0.5 * yaw).sin())
}

impl Simulator {
    pub fn new(params: SimParams, initial: RigidBody) -> Self {
        let a = &params.airframe;
        let model = Model::new(a.clone(), params.gravity, params.motors.time_constant);
        let mixer = Mixer::new(a.mass, a.arm_length, a.drag_ratio);
        let controller = RateController::new(&params.rate_controller, *model.inertia());
        let mut sim = Simulator {
            imu: Imu::new(params.imu.clone()),
            rng: Pcg64Mcg::seed_from_u64(params.seed),
            model,
            mixer,
            controller,
            initial,
            vehicle: Vehicle {
                body: initial,
                motors: Vector4::zeros(),
            },
            landed: false,
            params,
        };
        sim.landed = sim.on_ground(&initial);
        sim
    }

    /// Back to the initial state: motors stopped, biases zero, RNG reseeded.
    pub fn reset(&mut self) {
        *self = Simulator::new(self.params.clone(), self.initial);
    }

    /// New IMU noise parameters, from the next sample on (and after a reset).
    pub fn set_imu(&mut self, imu: ImuParams) {
        self.imu.set_params(imu.clone());
        self.params.imu = imu;
    }

    pub fn params(&self) -> &SimParams {
        &self.params
    }
    pub fn model(&self) -> &Model {
        &self.model
    }
    pub fn mixer(&self) -> &Mixer {
        &self.mixer
    }
    pub fn vehicle(&self) -> &Vehicle {
        &self.vehicle
    }
    pub fn landed(&self) -> bool {
        self.landed
    }

    fn on_ground(&self, b: &RigidBody) -> bool {
        self.params.ground && b.p.z <= 0.0 && b.v.z <= 0.0
    }

    /// Puts the body at `body` now (a teleport between two steps): the motors, the IMU's
    /// biases and the RNG carry on; ground contact is decided afresh, as after a step.
    pub fn set_body(&mut self, body: RigidBody) {
        self.vehicle.body = body;
        self.landed = self.on_ground(&body);
    }

    /// The body's linear and angular acceleration in the world frame [m/s², rad/s²] in the
    /// current state under its current motor thrusts (zero while it rests on the ground).
    pub fn acceleration(&self) -> (Vector3<f64>, Vector3<f64>) {
        if self.landed {
            return (Vector3::zeros(), Vector3::zeros());
        }
        let b = &self.vehicle.body;
        let (thrust, torque) = self.model.wrench(&self.vehicle.motors);
        let d = self.model.body_derivative(b, thrust, &torque);
        (d.v, crate::dynamics::rotate(&b.q, &d.w))
    }

    /// Saturated motor thrust commands [N] for `cmd` in the current state.
    pub fn motor_commands(&self, cmd: &Command) -> (Vector4<f64>, Saturated) {
        let raw = match cmd.mode {
            Mode::Motors => Vector4::from(cmd.u),
            Mode::Mixer => self.mixer.mix(&cmd.u),
            Mode::Rates => {
                let w_cmd = Vector3::new(cmd.u[1], cmd.u[2], cmd.u[3]);
                let tau = self.controller.torque(&w_cmd, &self.vehicle.body.w);
                self.mixer.mix(&self.mixer.inputs_for(cmd.u[0], &tau))
            }
        };
        self.params.motors.saturate(&raw)
    }

    /// Starts the motors already turning at `cmd`'s thrusts, as if it had been held for ever
    /// (used when a run begins in flight).
    pub fn spin_up(&mut self, cmd: &Command) {
        self.vehicle.motors = self.motor_commands(cmd).0;
    }

    /// The outputs of the current state (e.g. for t = 0), without advancing it.
    pub fn observe(&mut self, cmd: &Command, dt: f64) -> Outputs {
        let (motor_cmd, saturated) = self.motor_commands(cmd);
        self.outputs(motor_cmd, saturated, dt)
    }

    fn outputs(&mut self, motor_cmd: Vector4<f64>, saturated: Saturated, dt: f64) -> Outputs {
        let b = self.vehicle.body;
        let motors = if self.model.has_motor_lag() {
            self.vehicle.motors
        } else {
            motor_cmd
        };
        let truth = if self.landed {
            // The ground carries what the rotors do not: the accelerometer reads g, level-up.
            ImuSample {
                gyro: b.w,
                accel: crate::dynamics::rotate_inverse(
                    &b.q,
                    &Vector3::new(0.0, 0.0, self.params.gravity),
                ),
            }
        } else {
            ImuSample {
                gyro: b.w,
                accel: self.model.specific_force_body(&b, motors.sum()),
            }
        };
        Outputs {
            body: b,
            imu: self.imu.sample(&truth, dt, &mut self.rng),
            motors,
            motor_cmd,
            saturated,
            landed: self.landed,
        }
    }

    /// [`Simulator::step`], with a non-finite result (state, IMU or motors) handled as `policy`
    /// says: never returned as outputs.
    pub fn step_guarded(&mut self, cmd: &Command, dt: f64, policy: NonFinitePolicy) -> Guarded {
        let out = self.step(cmd, dt);
        if out.is_finite() {
            return Guarded::Finite(out);
        }
        match policy {
            NonFinitePolicy::Reset => {
                self.reset();
                Guarded::Reset(self.observe(cmd, dt))
            }
            NonFinitePolicy::Stop => Guarded::Stopped,
        }
    }

    /// Advances the vehicle by `dt` seconds under `cmd` (held for the whole step).
    pub fn step(&mut self, cmd: &Command, dt: f64) -> Outputs {
        let (motor_cmd, saturated) = self.motor_commands(cmd);
        let prev = self.vehicle;
        let mut next = self
            .model
            .step(&prev, &motor_cmd, dt, self.params.integrator);
        if self.on_ground(&next.body) || (self.params.ground && next.body.p.z < 0.0) {
            next.body = if self.landed {
                prev.body
            } else {
                RigidBody {
                    p: Vector3::new(next.body.p.x, next.body.p.y, 0.0),
                    q: yaw_only(&next.body.q),
                    v: Vector3::zeros(),
                    w: Vector3::zeros(),
                }
            };
            self.landed = true;
        } else {
            self.landed = false;
        }
        self.vehicle = next;
        self.outputs(motor_cmd, saturated, dt)
    }
}

#[cfg(test)]
mod tests;
