//! `quadsim sim`: fly a scenario as fast as possible and record what the node would publish.
//!
//! Tick `k` is at `k · period`. The state at tick 0 is published first; then each tick applies the
//! commands due by then (zero-order hold), steps once, and publishes the state at tick `k + 1`.
//! A scenario whose first command is at t = 0 starts with the motors already turning at it.

use std::collections::BTreeMap;
use std::io::{Seek, Write};

use crate::command::Command;
use crate::config::Config;
use crate::record::{
    Batch, ChannelId, RecordError, RecordStats, Recorder, RecorderThread, WriterGone,
};
use crate::ros::convert::StateMessages;
use crate::ros::msgs::{self, Header};
use crate::ros::qos::Qos;
use crate::ros::schema;
use crate::ros::topics::Topics;
use crate::scenario::Scenario;
use crate::sim::{Outputs, Simulator};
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
    pub record: Option<RecordStats>,
}

struct Channels {
    pose: ChannelId,
    twist: ChannelId,
    odom: ChannelId,
    imu: ChannelId,
    cmd: ChannelId,
}

/// Ticks per batch handed to the recorder thread.
const BATCH_TICKS: usize = 250;

/// The recording side of an offline run: messages are serialized here and compressed and
/// written on the recorder's own thread.
struct Log<W: Write + Seek + Send + 'static> {
    th: RecorderThread<W>,
    batch: Batch,
    ch: Channels,
}

impl<W: Write + Seek + Send + 'static> Log<W> {
    fn new(
        w: W,
        topics: &Topics,
        config: &Config,
        scenario_text: &str,
    ) -> Result<Self, RecordError> {
        let mut rec = Recorder::new(w)?;
        let q = Qos::STATE;
        let ch = Channels {
            pose: rec.add_topic(&topics.pose, &schema::POSE_STAMPED, &q)?,
            twist: rec.add_topic(&topics.twist, &schema::TWIST_STAMPED, &q)?,
            odom: rec.add_topic(&topics.odom, &schema::ODOMETRY, &q)?,
            imu: rec.add_topic(&topics.imu, &schema::IMU, &q)?,
            cmd: rec.add_topic(&topics.cmd, &schema::COMMAND, &q)?,
        };
        let config_yaml = config.to_yaml();
        rec.metadata(
            "quadsim",
            BTreeMap::from([
                ("version".into(), env!("CARGO_PKG_VERSION").into()),
                ("mode".into(), "sim".into()),
                ("config".into(), config_yaml.clone()),
                ("scenario".into(), scenario_text.into()),
                ("period_ns".into(), config.period_ns().to_string()),
                ("seed".into(), config.seed.to_string()),
            ]),
        )?;
        rec.attach(
            "config.yaml",
            "application/yaml",
            SimTime::ZERO,
            config_yaml.as_bytes(),
        )?;
        Ok(Log {
            th: RecorderThread::spawn(rec, 8)?,
            batch: Batch::default(),
            ch,
        })
    }

    /// Hands the batch over once it holds `BATCH_TICKS` ticks. `Err` only when the writer
    /// thread has failed; [`Log::finish`] then returns its error.
    fn state(&mut self, t: SimTime, m: &StateMessages) -> Result<(), WriterGone> {
        self.batch.push(self.ch.pose, t, &m.pose);
        self.batch.push(self.ch.twist, t, &m.twist);
        self.batch.push(self.ch.odom, t, &m.odom);
        self.batch.push(self.ch.imu, t, &m.imu);
        if self.batch.len() >= 4 * BATCH_TICKS {
            self.th.send(std::mem::take(&mut self.batch))?;
        }
        Ok(())
    }

    fn finish(self, stats: BTreeMap<String, String>) -> Result<(W, RecordStats), RecordError> {
        // A failed send means the writer stopped; finish() then reports its error.
        let _ = self
            .th
            .send(self.batch)
            .and_then(|()| self.th.metadata("quadsim.stats", stats));
        self.th.finish()
    }

    fn command(&mut self, applied: SimTime, stamp: SimTime, c: &Command) {
        let msg = msgs::Command {
            header: Header {
                stamp: stamp.into(),
                frame_id: String::new(),
            },
            mode: c.mode.wire(),
            u: c.u,
        };
        self.batch.push(self.ch.cmd, applied, &msg);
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
        .map(|w| Log::new(w, &topics, config, scenario_text))
        .transpose()?;

    let mut sim = Simulator::new(config.sim_params(), scenario.initial);
    let (gyro_std, accel_std) = crate::sensors::Imu::new(config.imu.clone()).noise_std(dt);
    let mut msgs = StateMessages::new(gyro_std * gyro_std, accel_std * accel_std);

    let mut current = Command::IDLE;
    let mut next = scenario.commands.iter().peekable();
    let mut apply_due = |tick: u64, current: &mut Command, log: &mut Option<Log<W>>| {
        while let Some(tc) = next.next_if(|tc| tc.t.ceil_tick(period) <= tick) {
            *current = tc.command;
            if let Some(l) = log.as_mut() {
                l.command(SimTime::from_tick(tick, period), tc.t, &tc.command);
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
        writer_failed |= l.state(SimTime::ZERO, &msgs).is_err();
    }
    let mut ticks = 0;
    while ticks < total && !writer_failed {
        let k = ticks;
        if k > 0 {
            apply_due(k, &mut current, &mut log);
        }
        last = sim.step(&current, dt);
        saturated_ticks += last.saturated.any() as u64;
        let t = SimTime::from_tick(k + 1, period);
        if let Some(l) = log.as_mut() {
            msgs.update(t, &last);
            writer_failed |= l.state(t, &msgs).is_err();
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
            record,
        },
        out,
    ))
}
