//! The config path of `quadsim run --config FILE --ros-args --params-file P -p key:=value`.
//!
//! The input is up to three parts separated by NUL bytes: the config file (params-file shape;
//! the embedded default when it is empty or does not load), a params file merged over it, and
//! ROS arguments, one per line (`-p`, `key:=value`, ...), parsed as `--ros-args` and whose `-p`
//! overrides are applied last. Nothing may panic. Whatever loads must survive what the recorder
//! and `quadsim resim` do with it (written as YAML, read back to the same config) and build a
//! simulator that steps.
#![no_main]

use libfuzzer_sys::fuzz_target;
use quadsim::command::Command;
use quadsim::config::Config;
use quadsim::ros::args::RosArgs;
use quadsim::sim::Simulator;
use std::sync::OnceLock;

/// The embedded default, parsed once (parsing it on every input would halve the speed).
fn default() -> &'static Config {
    static DEFAULT: OnceLock<Config> = OnceLock::new();
    DEFAULT.get_or_init(Config::embedded_default)
}

fn usable(c: &Config) {
    let yaml = c.to_yaml();
    let back = Config::from_yaml(&yaml)
        .unwrap_or_else(|e| panic!("a loaded config does not load again: {e}\n{yaml}"));
    assert_eq!(
        back.to_yaml(),
        yaml,
        "the YAML round trip changed the config"
    );
    assert!(c.period_ns() > 0);
    let mut sim = Simulator::new(c.sim_params(), c.initial_state.body());
    let dt = c.dt();
    sim.observe(&Command::IDLE, dt);
    for _ in 0..3 {
        sim.step(&Command::IDLE, dt);
    }
}

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    let mut parts = text.splitn(3, '\0');
    let (file, params_file, args) = (parts.next().unwrap_or(""), parts.next(), parts.next());
    let mut config = match Config::from_yaml(file) {
        Ok(c) => {
            usable(&c);
            c
        }
        Err(_) => default().clone(),
    };
    if let Some(p) = params_file.filter(|p| !p.is_empty()) {
        if let Ok(c) = config.overlay_params_file(p) {
            usable(&c);
            config = c;
        }
    }
    let Some(args) = args else {
        return;
    };
    let args: Vec<String> = args.lines().map(str::to_string).collect();
    let Ok(ros) = RosArgs::parse(&args) else {
        return;
    };
    if let Ok(c) = config.overlay_params(&ros.params_for(quadsim::config::NODE_NAME)) {
        usable(&c);
    }
});
