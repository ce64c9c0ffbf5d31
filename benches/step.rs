//! Step and serialization costs, side by side with a bare nalgebra implementation of the seed's
//! equations (the limit an abstraction-free loop reaches on this machine).
//!
//! `cargo bench --bench step`; figures per iteration (steps/s = 1 / time).

#![allow(clippy::unwrap_used)] // a test (or bench) helper may unwrap

use criterion::{criterion_group, criterion_main, Criterion};
use nalgebra::{Quaternion, Vector3, Vector4};
use std::hint::black_box;

use quadsim::command::{Command, Mode};
use quadsim::config::Config;
use quadsim::convert::StateMessages;
use quadsim::dynamics::{Integrator, Model, RigidBody, Vehicle};
use quadsim::ros::msgs::to_cdr;
use quadsim::sim::Simulator;

const DT: f64 = 1e-3;

/// The seed's model written straight in nalgebra, no structs beyond the state.
mod bare {
    use super::*;
    pub type X = (Vector3<f64>, Quaternion<f64>, Vector3<f64>, Vector3<f64>);
    const M: f64 = 0.8;
    const L: f64 = 0.5;
    const K: f64 = 100.0;
    const G: f64 = 9.81;

    #[inline(always)]
    pub fn f(x: &X, fm: &Vector4<f64>) -> X {
        let (_, q, v, w) = x;
        let i = Vector3::new(0.001, 0.001, 0.002);
        let tau = Vector3::new(
            L * (fm[1] - fm[3]),
            L * (fm[2] - fm[0]),
            (fm[0] - fm[1] + fm[2] - fm[3]) / K,
        );
        let c = Vector3::new(0.0, 0.0, fm.sum() / M);
        let u = q.imag();
        let t = 2.0 * u.cross(&c);
        let a = c + t * q.w + u.cross(&t) - Vector3::new(0.0, 0.0, G);
        let wd = (tau - w.cross(&i.component_mul(w))).component_div(&i);
        (*v, q * Quaternion::from_imag(*w) * 0.5, a, wd)
    }

    #[inline(always)]
    pub fn add(x: &X, h: f64, d: &X) -> X {
        (x.0 + d.0 * h, x.1 + d.1 * h, x.2 + d.2 * h, x.3 + d.3 * h)
    }

    pub fn euler(x: &X, fm: &Vector4<f64>) -> X {
        let mut n = add(x, DT, &f(x, fm));
        n.1 = n.1.normalize();
        n
    }

    pub fn rk4(x: &X, fm: &Vector4<f64>) -> X {
        let k1 = f(x, fm);
        let k2 = f(&add(x, DT / 2.0, &k1), fm);
        let k3 = f(&add(x, DT / 2.0, &k2), fm);
        let k4 = f(&add(x, DT, &k3), fm);
        let s = (
            (k1.0 + (k2.0 + k3.0) * 2.0 + k4.0) / 6.0,
            (k1.1 + (k2.1 + k3.1) * 2.0 + k4.1) / 6.0,
            (k1.2 + (k2.2 + k3.2) * 2.0 + k4.2) / 6.0,
            (k1.3 + (k2.3 + k3.3) * 2.0 + k4.3) / 6.0,
        );
        let mut n = add(x, DT, &s);
        n.1 = n.1.normalize();
        n
    }
}

fn start() -> RigidBody {
    let mut b = RigidBody::at_rest(Vector3::new(0.0, 0.0, 2.0));
    b.w = Vector3::new(0.1, -0.2, 0.3);
    b
}

fn bench_steps(c: &mut Criterion) {
    let seed = Config::from_yaml(include_str!("../config/seed.yaml")).unwrap();
    let model = Model::new(seed.airframe.clone(), seed.gravity, 0.0);
    let fm = Vector4::new(1.97, 1.98, 1.97, 1.96);
    let mut g = c.benchmark_group("step");
    for (name, integrator) in [("rk4", Integrator::Rk4), ("euler", Integrator::Euler)] {
        let mut x = Vehicle {
            body: start(),
            motors: fm,
        };
        g.bench_function(format!("{name}/quadsim"), |b| {
            b.iter(|| {
                x = model.step(black_box(&x), black_box(&fm), DT, integrator);
            })
        });
        let b0 = start();
        let mut y: bare::X = (b0.p, b0.q, b0.v, b0.w);
        let step = if integrator == Integrator::Rk4 {
            bare::rk4
        } else {
            bare::euler
        };
        g.bench_function(format!("{name}/bare_nalgebra"), |b| {
            b.iter(|| {
                y = step(black_box(&y), black_box(&fm));
            })
        });
    }
    // The whole simulator with the default config (rates controller, lag, drag, ground, IMU noise).
    let mut sim = Simulator::new(Config::default().sim_params(), start());
    let cmd = Command::new(Mode::Rates, [9.81, 0.1, 0.0, 0.2]);
    sim.spin_up(&cmd);
    g.bench_function("simulator/default_config", |b| {
        b.iter(|| black_box(sim.step(black_box(&cmd), DT)))
    });
    g.finish();
}

fn bench_cdr(c: &mut Criterion) {
    let mut sim = Simulator::new(Config::default().sim_params(), start());
    let out = sim.step(&Command::new(Mode::Rates, [9.81, 0.1, 0.0, 0.2]), DT);
    let mut msgs = StateMessages::new(1e-6, 1e-4);
    msgs.update(quadsim::time::Stamp::from_nanos(1_000_000), &out);
    let mut buf = Vec::with_capacity(1024);
    let mut g = c.benchmark_group("cdr");
    g.bench_function("pose", |b| {
        b.iter(|| to_cdr(black_box(&msgs.pose), &mut buf))
    });
    g.bench_function("imu", |b| b.iter(|| to_cdr(black_box(&msgs.imu), &mut buf)));
    g.bench_function("odom", |b| {
        b.iter(|| to_cdr(black_box(&msgs.odom), &mut buf))
    });
    g.finish();
}

criterion_group!(benches, bench_steps, bench_cdr);
criterion_main!(benches);
