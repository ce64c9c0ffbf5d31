//! `quadsim sim`: fly a scenario as fast as possible and record what the node would publish.
//!
//! Tick `k` is at `k · period`. The state at tick 0 is published first; then each tick applies the
//! commands due by then (zero-order hold), steps once, and publishes the state at tick `k + 1`.
//! A scenario whose first command is at t = 0 starts with the motors already turning at it.

use std::collections::BTreeMap;
use std::io::{Seek, Write};

use crate::command::Command;
use crate::config::Config;
use crate::record::{Extras, RecordError, RecordStats, SessionLog};
use crate::ros::convert::StateMessages;
use crate::ros::msgs::{self, Header};
use crate::ros::topics::Topics;
use crate::scenario::Scenario;
use crate::sim::{Guarded, Outputs, Simulator};
use crate::time::SimTime;

/// What an offline run did.
#[derive(Clone, Debug)]
pub struct RunSummary {
    /// Steps taken.
    pub ticks: u64,
    pub sim_time: SimTime,
    /// The outputs of the last tick.
    pub last: Outputs,
    /// Ticks on which some motor was saturated.
    pub saturated_ticks: u64,
    /// Steps that produced a non-finite state (never recorded; see `on_non_finite`).
    pub non_finite: u64,
    /// The tick a non-finite state stopped the run at (`on_non_finite: stop`).
    pub stopped_at: Option<u64>,
    pub record: Option<RecordStats>,
}

/// Ticks per batch handed to the recorder thread.
const BATCH_TICKS: usize = 250;

fn start_log<W: Write + Seek + Send + 'static>(
    w: W,
    topics: &Topics,
    config: &Config,
    scenario_text: &str,
) -> Result<SessionLog<W>, RecordError> {
    let config_yaml = config.to_yaml();
    let metadata = BTreeMap::from([
        ("version".into(), env!("CARGO_PKG_VERSION").into()),
        ("mode".into(), "sim".into()),
        ("config".into(), config_yaml.clone()),
        ("scenario".into(), scenario_text.into()),
        ("period_ns".into(), config.period_ns().to_string()),
        ("seed".into(), config.seed.to_string()),
    ]);
    SessionLog::start(
        w,
        topics,
        &config.qos,
        Extras::default(),
        metadata,
        &config_yaml,
    )
}

fn command_msg(stamp: SimTime, c: &Command) -> msgs::Command {
    msgs::Command {
        header: Header {
            stamp: stamp.into(),
            frame_id: String::new(),
        },
        mode: c.mode.wire(),
        u: c.u,
    }
}

/// Runs `scenario` under `config`, recording to `out` when given. `progress(done, total)` is
/// called every 1000 ticks.
pub fn run<W: Write + Seek + Send + 'static>(
    config: &Config,
    scenario: &Scenario,
    scenario_text: &str,
    out: Option<W>,
    mut progress: impl FnMut(u64, u64),
) -> Result<(RunSummary, Option<W>), RecordError> {
    let period = config.period_ns();
    let dt = config.dt();
    let total = scenario.duration.ceil_tick(period);
    let topics = Topics::default();
    let mut log = out
        .map(|w| start_log(w, &topics, config, scenario_text))
        .transpose()?;

    let mut sim = Simulator::new(config.sim_params(), scenario.initial);
    let (gyro_std, accel_std) = crate::sensors::Imu::new(config.imu.clone()).noise_std(dt);
    let mut msgs = StateMessages::new(gyro_std * gyro_std, accel_std * accel_std);

    let mut current = Command::IDLE;
    let mut next = scenario.commands.iter().peekable();
    let mut apply_due = |tick: u64, current: &mut Command, log: &mut Option<SessionLog<W>>| {
        while let Some(tc) = next.next_if(|tc| tc.t.ceil_tick(period) <= tick) {
            *current = tc.command;
            if let Some(l) = log.as_mut() {
                l.command(
                    SimTime::from_tick(tick, period),
                    &command_msg(tc.t, &tc.command),
                );
            }
        }
    };

    apply_due(0, &mut current, &mut log);
    if scenario
        .commands
        .first()
        .is_some_and(|c| c.t == SimTime::ZERO)
    {
        sim.spin_up(&current);
    }
    let mut last = sim.observe(&current, dt);
    let mut saturated_ticks = 0;
    let mut writer_failed = false;
    if let Some(l) = log.as_mut() {
        msgs.update(SimTime::ZERO, &last);
        l.state(SimTime::ZERO, &msgs);
    }
    let (mut non_finite, mut stopped_at) = (0, None);
    let mut ticks = 0;
    while ticks < total && !writer_failed {
        let k = ticks;
        if k > 0 {
            apply_due(k, &mut current, &mut log);
        }
        match sim.step_guarded(&current, dt, config.on_non_finite) {
            Guarded::Finite(out) => last = out,
            Guarded::Reset(out) => {
                non_finite += 1;
                last = out;
            }
            Guarded::Stopped => {
                non_finite += 1;
                stopped_at = Some(k + 1);
                break;
            }
        }
        saturated_ticks += last.saturated.any() as u64;
        let t = SimTime::from_tick(k + 1, period);
        if let Some(l) = log.as_mut() {
            msgs.update(t, &last);
            l.state(t, &msgs);
            if l.pending() >= 4 * BATCH_TICKS {
                // Err only when the writer has failed; finish() below then returns its error.
                writer_failed |= l.hand_over().is_err();
            }
        }
        ticks = k + 1;
        if ticks % 1000 == 0 {
            progress(ticks, total);
        }
    }

    let (record, out) = match log {
        Some(l) => {
            let (w, stats) = l.finish(BTreeMap::from([
                ("ticks".into(), ticks.to_string()),
                ("sim_time_ns".into(), (ticks * period).to_string()),
                ("saturated_ticks".into(), saturated_ticks.to_string()),
                ("non_finite".into(), non_finite.to_string()),
            ]))?;
            (Some(stats), Some(w))
        }
        None => (None, None),
    };
    Ok((
        RunSummary {
            ticks,
            sim_time: SimTime::from_tick(ticks, period),
            last,
            saturated_ticks,
            non_finite,
            stopped_at,
            record,
        },
        out,
    ))
}
