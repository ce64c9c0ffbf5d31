//! The work of one node tick for a fleet of N vehicles, on the loop thread alone: the engine's
//! step of every vehicle (RK4, noise on), the conversion to messages and the CDR encoding of
//! every message due (what the recorder writes and DDS publishes). Prints p50/p99/max per tick
//! and per vehicle for N = 1, 10, 30, 100, every topic every tick and, for 100, the state at
//! 100 Hz (`publish.rate_hz`).
//!
//!     cargo bench --bench fleet_tick [-- TICKS]

#![allow(clippy::unwrap_used)] // a test (or bench) helper may unwrap

#[path = "common/fleet_commands.rs"]
mod fleet_commands;
use fleet_commands::fleet_commands;
use std::time::Instant;

use quadsim::config::{Config, StateRates};
use quadsim::engine::{Engine, EngineSpec, Inputs, Tick, VehicleSpec};
use quadsim::ros::encoded::Encoded;

fn run(n: usize, ticks: usize, decimated: bool) -> Vec<u64> {
    let mut c = Config::default();
    c.fleet.count = Some(n);
    c.initial_state.position = [0.0, 0.0, 5.0];
    if decimated {
        c.publish.rate_hz = StateRates {
            pose: Some(100.0),
            twist: Some(100.0),
            odom: Some(100.0),
            imu: Some(100.0),
        };
    }
    let mut e = Engine::new(
        EngineSpec::node(&c, 0, "/quadsim"),
        &VehicleSpec::fleet(&c),
        &Inputs::default(),
    );
    let mut cdr = Encoded::default();
    let mut inputs = Inputs::default();
    let mut out = Vec::with_capacity(ticks);
    for k in 0..ticks + 100 {
        fleet_commands(&mut inputs, k, n);
        let t0 = Instant::now();
        let Tick::Stepped(o) = e.tick(&inputs) else {
            panic!("halted")
        };
        cdr.encode(&o, None);
        let dt = t0.elapsed().as_nanos() as u64;
        if k >= 100 {
            out.push(dt); // after the buffers have grown
        }
    }
    out.sort_unstable();
    out
}

fn main() {
    let ticks: usize = std::env::args()
        .nth(1)
        .and_then(|a| a.parse().ok())
        .unwrap_or(20_000);
    println!("tick compute (engine step + messages + CDR of everything due), {ticks} ticks each");
    println!(
        "{:>5} {:>10} {:>10} {:>10} {:>10} {:>14}",
        "N", "p50 [us]", "p99 [us]", "max [us]", "p50/veh", "of a 1 ms tick"
    );
    for (n, dec) in [
        (1, false),
        (10, false),
        (30, false),
        (100, false),
        (100, true),
    ] {
        let t = run(n, ticks, dec);
        let q = |p: f64| t[((t.len() - 1) as f64 * p) as usize] as f64 / 1000.0;
        let label = if dec {
            format!("{n}@100")
        } else {
            n.to_string()
        };
        println!(
            "{label:>5} {:>10.2} {:>10.2} {:>10.2} {:>10.3} {:>13.1}%",
            q(0.5),
            q(0.99),
            q(1.0),
            q(0.5) / n as f64,
            q(0.99) / 10.0
        );
    }
}
