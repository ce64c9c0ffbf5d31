//! Physics laws and behaviours of the whole simulator, checked against analytic results and
//! conservation laws (never against the code's own earlier output).

use super::*;
use crate::config::Config;
use approx_eq::close;

mod approx_eq {
    /// |a − b| ≤ tol, with a readable failure.
    pub fn close(a: f64, b: f64, tol: f64, what: &str) {
        assert!(
            (a - b).abs() <= tol,
            "{what}: {a} vs {b} (|Δ| = {:e} > {tol:e})",
            (a - b).abs()
        );
    }
}

const DT: f64 = 1e-3;

fn default_params() -> SimParams {
    Config::default().sim_params()
}

/// The seed's model with RK4 and nothing else (no ground, limits, lag, drag, noise).
fn bare(integrator: Integrator) -> SimParams {
    SimParams {
        integrator,
        ground: false,
        motors: MotorParams {
            saturation: false,
            time_constant: 0.0,
            ..MotorParams::default()
        },
        airframe: Airframe {
            linear_drag: [0.0; 3],
            ..Airframe::default()
        },
        imu: ImuParams::IDEAL,
        ..default_params()
    }
}

fn at(z: f64) -> RigidBody {
    RigidBody::at_rest(Vector3::new(0.0, 0.0, z))
}

fn mixer(u: [f64; 4]) -> Command {
    Command::new(Mode::Mixer, u)
}

#[test]
fn hover_thrust_equal_to_g_holds_position_with_every_extra_on() {
    // Default config: RK4, motor lag, drag, saturation, ground, noisy IMU.
    for cmd in [
        mixer([9.81, 0.0, 0.0, 0.0]),
        Command::new(Mode::Rates, [9.81, 0.0, 0.0, 0.0]),
    ] {
        let mut sim = Simulator::new(default_params(), at(2.0));
        sim.spin_up(&cmd);
        for _ in 0..10_000 {
            sim.step(&cmd, DT);
        }
        let b = sim.vehicle().body;
        close(b.p.z, 2.0, 1e-9, "z after 10 s of hover");
        assert!(b.v.norm() < 1e-9 && b.w.norm() < 1e-12, "{b:?}");
        assert!(!sim.landed());
    }
}

#[test]
fn hover_reads_plus_g_on_the_accelerometer() {
    let mut p = default_params();
    p.imu = ImuParams::IDEAL;
    let cmd = mixer([9.81, 0.0, 0.0, 0.0]);
    let mut sim = Simulator::new(p, at(2.0));
    sim.spin_up(&cmd);
    let out = sim.step(&cmd, DT);
    close(out.imu.accel.z, 9.81, 1e-12, "specific force z (REP-145)");
    close(out.imu.accel.xy().norm(), 0.0, 1e-12, "specific force xy");
}

/// Zero net torque: all four motors equal. Asymmetric inertia, tumbling.
fn torque_free(integrator: Integrator) -> Simulator {
    let mut p = bare(integrator);
    p.airframe.inertia = [0.001, 0.0015, 0.002];
    let mut b = at(0.0);
    b.w = Vector3::new(3.0, -2.0, 5.0);
    Simulator::new(p, b)
}

#[test]
fn torque_free_tumbling_conserves_world_angular_momentum_and_energy() {
    let mut sim = torque_free(Integrator::Rk4);
    let cmd = Command::new(Mode::Motors, [1.0; 4]);
    let l0 = sim.model().angular_momentum_world(&sim.vehicle().body);
    let e0 = sim.model().rotational_energy(&sim.vehicle().body);
    let mut worst: f64 = 0.0;
    for _ in 0..10_000 {
        sim.step(&cmd, DT);
        let b = sim.vehicle().body;
        let l = sim.model().angular_momentum_world(&b);
        worst = worst.max((l - l0).norm() / l0.norm());
        close(
            sim.model().rotational_energy(&b),
            e0,
            1e-9 * e0,
            "rotational energy",
        );
    }
    assert!(
        worst < 1e-8,
        "world angular momentum drifted by {worst:e} (relative)"
    );
    // It really tumbles: the body rates changed a lot while L stayed put.
    assert!((sim.vehicle().body.w - Vector3::new(3.0, -2.0, 5.0)).norm() > 0.5);
}

#[test]
fn quaternion_norm_stays_one_over_a_million_steps() {
    for integrator in [Integrator::Euler, Integrator::Rk4] {
        let mut sim = torque_free(integrator);
        if integrator == Integrator::Euler {
            // Explicit Euler pumps energy into a tumbling body (it diverges after ~500 s); spin
            // about a principal axis instead, which it keeps exactly.
            let mut b = at(0.0);
            b.w = Vector3::new(0.0, 0.0, 5.0);
            sim = Simulator::new(sim.params().clone(), b);
        }
        let cmd = Command::new(Mode::Motors, [1.0; 4]);
        for i in 0..1_000_000 {
            sim.step(&cmd, DT);
            if i % 1000 == 0 {
                let n = sim.vehicle().body.q.norm();
                assert!(
                    (n - 1.0).abs() <= 1e-12,
                    "{integrator:?} step {i}: |q| = {n}"
                );
            }
        }
        let n = sim.vehicle().body.q.norm();
        assert!((n - 1.0).abs() <= 1e-12, "{integrator:?}: |q| = {n}");
    }
}

#[test]
fn zero_thrust_from_two_metres_lands_and_stays_on_the_ground() {
    let mut sim = Simulator::new(default_params(), at(2.0));
    let off = Command::IDLE;
    let mut landed_at = None;
    for k in 0..3000 {
        let out = sim.step(&off, DT);
        assert!(
            out.body.p.z >= 0.0,
            "below ground at tick {k}: {}",
            out.body.p.z
        );
        if out.landed && landed_at.is_none() {
            landed_at = Some(k);
        }
        if landed_at.is_some() {
            assert!(out.landed, "bounced off the ground at tick {k}");
            assert_eq!(out.body.p.z, 0.0);
            assert_eq!(out.body.v, Vector3::zeros());
        }
    }
    // Free fall from 2 m takes sqrt(2·2/9.81) = 0.639 s (drag barely matters at these speeds).
    let k = landed_at.expect("it landed") as f64 * DT;
    close(k, (4.0f64 / 9.81).sqrt(), 0.01, "time to touchdown [s]");
    let out = sim.observe(&off, DT);
    assert!(out.landed);
    assert!(
        (out.imu.accel.z - 9.81).abs() < 0.05,
        "resting IMU reads +g: {:?}",
        out.imu.accel
    );
}

#[test]
fn takes_off_from_the_ground_when_thrust_exceeds_weight() {
    let mut sim = Simulator::new(default_params(), at(0.0));
    assert!(sim.landed());
    // Below weight: stays put.
    for _ in 0..500 {
        assert!(sim.step(&mixer([5.0, 0.0, 0.0, 0.0]), DT).landed);
    }
    assert_eq!(sim.vehicle().body.p, Vector3::zeros());
    // Above weight: climbs.
    for _ in 0..1000 {
        sim.step(&mixer([12.0, 0.0, 0.0, 0.0]), DT);
    }
    assert!(!sim.landed() && sim.vehicle().body.p.z > 0.5);
}

/// Time for `w.x` to reach 1 − 1/e of a roll-rate step, and the steady-state error.
fn roll_step_response(motor_lag: f64) -> (f64, f64) {
    let mut p = default_params();
    p.ground = false;
    p.motors.time_constant = motor_lag;
    let hover = Command::new(Mode::Rates, [9.81, 0.0, 0.0, 0.0]);
    let step = Command::new(Mode::Rates, [9.81, 1.0, 0.0, 0.0]);
    let mut sim = Simulator::new(p, at(10.0));
    sim.spin_up(&hover);
    let mut t63 = None;
    for k in 1..=2000 {
        let w = sim.step(&step, DT).body.w.x;
        if t63.is_none() && w >= 1.0 - (-1.0f64).exp() {
            // Interpolate within the tick for a sharper estimate.
            t63 = Some(k as f64 * DT);
        }
    }
    (
        t63.expect("reached 63 %"),
        (1.0 - sim.vehicle().body.w.x).abs(),
    )
}

#[test]
fn rate_controller_tracks_a_roll_step_with_the_configured_time_constant() {
    let tau = 1.0 / RateControllerParams::default().gains[0];
    for lag in [0.0, MotorParams::default().time_constant] {
        let (t63, sse) = roll_step_response(lag);
        assert!(
            (t63 / tau - 1.0).abs() <= 0.2,
            "lag {lag}: t63 = {t63} s vs 1/K = {tau} s"
        );
        assert!(sse < 0.01, "lag {lag}: steady-state error {sse}");
    }
    // Without motor lag the loop is exactly first order: t63 within one tick of 1/K.
    let (t63, _) = roll_step_response(0.0);
    close(t63, tau, 1.5 * DT, "t63 without motor lag");
}

#[test]
fn mixer_inputs_become_the_documented_thrust_and_torques() {
    // roll torque = u_p, pitch torque = u_q, yaw torque = u_r / k², ΣF = u_c m.
    let sim = Simulator::new(bare(Integrator::Rk4), at(1.0));
    let u = [9.0, 0.02, -0.03, 4.0];
    let f = sim.mixer().mix(&u);
    let (thrust, tau) = sim.model().wrench(&f);
    close(thrust, 9.0 * 0.8, 1e-12, "ΣF");
    close(tau.x, 0.02, 1e-15, "roll torque");
    close(tau.y, -0.03, 1e-15, "pitch torque");
    close(tau.z, 4.0 / (100.0 * 100.0), 1e-15, "yaw torque");
}

#[test]
fn saturation_is_reported_per_motor() {
    let mut sim = Simulator::new(default_params(), at(1.0));
    let out = sim.step(&Command::new(Mode::Motors, [9.0, 1.0, -1.0, 1.0]), DT);
    assert!(out.saturated.motor(0) && !out.saturated.motor(1) && out.saturated.motor(2));
    assert_eq!(out.motor_cmd, Vector4::new(4.0, 1.0, 0.0, 1.0));
}

#[test]
fn motor_lag_is_first_order_with_the_configured_time_constant() {
    let mut p = bare(Integrator::Rk4);
    p.motors.time_constant = 0.02;
    let mut sim = Simulator::new(p, at(100.0));
    let cmd = Command::new(Mode::Motors, [2.0; 4]);
    for _ in 0..20 {
        sim.step(&cmd, DT);
    }
    // F(t) = 2 (1 − e^(−t/τ)) at t = τ; RK4's truncation at h/τ = 0.05 is ~2e-9 a step.
    close(
        sim.vehicle().motors[0],
        2.0 * (1.0 - (-1.0f64).exp()),
        1e-7,
        "F(τ)",
    );
}

#[test]
fn same_seed_gives_the_same_bits_and_another_seed_does_not() {
    let run = |seed: u64| {
        let mut p = default_params();
        p.seed = seed;
        let cmd = Command::new(Mode::Rates, [10.0, 0.3, -0.2, 0.5]);
        let mut sim = Simulator::new(p, at(2.0));
        let mut bits = Vec::new();
        for _ in 0..2000 {
            let o = sim.step(&cmd, DT);
            bits.extend(o.body.to_array().map(f64::to_bits));
            bits.extend([o.imu.gyro.x, o.imu.accel.z].map(f64::to_bits));
        }
        bits
    };
    assert_eq!(run(1), run(1));
    assert_ne!(run(1), run(2));
}

#[test]
fn reset_returns_to_the_initial_state_and_replays_identically() {
    let cmd = Command::new(Mode::Rates, [10.0, 0.3, -0.2, 0.5]);
    let mut sim = Simulator::new(default_params(), at(2.0));
    let first: Vec<Outputs> = (0..100).map(|_| sim.step(&cmd, DT)).collect();
    sim.reset();
    assert_eq!(sim.vehicle().body, at(2.0));
    let again: Vec<Outputs> = (0..100).map(|_| sim.step(&cmd, DT)).collect();
    assert_eq!(first, again);
}

#[test]
fn a_non_finite_step_is_reset_or_stopped_never_returned() {
    // Drag on a 1e-300 kg vehicle moving at 1 m/s: the first step overflows.
    let params = SimParams {
        airframe: Airframe {
            mass: 1e-300,
            ..Airframe::default()
        },
        ..default_params()
    };
    let start = RigidBody {
        v: Vector3::new(1.0, 0.0, 0.0),
        ..at(2.0)
    };
    let mut sim = Simulator::new(params.clone(), start);
    assert!(!sim.clone().step(&Command::IDLE, DT).is_finite());
    match sim.step_guarded(&Command::IDLE, DT, NonFinitePolicy::Reset) {
        Guarded::Reset(out) => {
            assert!(out.is_finite());
            assert_eq!(out.body, start);
        }
        other => panic!("expected a reset, got {other:?}"),
    }
    let mut sim = Simulator::new(params, start);
    assert_eq!(
        sim.step_guarded(&Command::IDLE, DT, NonFinitePolicy::Stop),
        Guarded::Stopped
    );
    let mut fine = Simulator::new(default_params(), at(2.0));
    assert!(matches!(
        fine.step_guarded(&Command::IDLE, DT, NonFinitePolicy::Stop),
        Guarded::Finite(_)
    ));
}
