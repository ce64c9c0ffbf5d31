//! `quadsim info FILE [--full]`: topics, types, counts, rates, duration; the session (which
//! command made it, its node and clock; an offline run's scenario), the config keys it did not
//! leave at their defaults (the whole recorded config with `--full`), timing statistics, failsafe
//! events and the input events (resets, teleports, spawns, deletions, parameter changes) from
//! the recording's input stream. One linear pass over the records, so it reads finalized files
//! and files cut short (before or after `quadsim salvage`) alike; the pass streams from the file
//! ([`LogInfo::read_from`]), one chunk resident at a time.

use mcap::records::Record;
use std::collections::BTreeMap;
use std::fmt;
use std::io::Read;

use super::meta::Meta;
use crate::engine::Input;

/// The type of the recording's input stream.
const INPUT_EVENT: &str = "quadsim_msgs/msg/InputEvent";

#[derive(Debug, thiserror::Error)]
pub enum LogError {
    #[error("not an MCAP recording: {0}")]
    NotMcap(String),
}

/// One topic of a recording.
#[derive(Clone, Debug, PartialEq)]
pub struct TopicInfo {
    pub topic: String,
    pub type_name: String,
    pub count: u64,
    pub first_ns: u64,
    pub last_ns: u64,
}

impl TopicInfo {
    /// Mean rate over the topic's own span [Hz] (None with fewer than two messages).
    pub fn rate_hz(&self) -> Option<f64> {
        (self.count > 1 && self.last_ns > self.first_ns)
            .then(|| (self.count - 1) as f64 / ((self.last_ns - self.first_ns) as f64 * 1e-9))
    }
}

/// What `quadsim info` reports.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct LogInfo {
    pub profile: String,
    pub library: String,
    /// The file ends with its summary and footer (not cut short).
    pub finalized: bool,
    /// Why reading stopped before the end, for a damaged file.
    pub damaged: Option<String>,
    pub messages: u64,
    pub first_ns: Option<u64>,
    pub last_ns: Option<u64>,
    /// In order of first appearance.
    pub topics: Vec<TopicInfo>,
    /// Metadata records by name (the last one wins).
    pub metadata: BTreeMap<String, BTreeMap<String, String>>,
    pub attachments: Vec<String>,
    /// The input events but the commands, in order: (tick, what), from the input stream (or,
    /// for a recording made before it, from `quadsim.stats`).
    pub inputs: Vec<(u64, Input)>,
    /// Whether the recording has an input stream.
    pub input_stream: bool,
}

impl LogInfo {
    /// What the recording in `bytes` holds.
    pub fn read(bytes: &[u8]) -> Result<LogInfo, LogError> {
        LogInfo::read_from(bytes, bytes.len() as u64)
    }

    /// What the recording streamed from `file` (`len` bytes long) holds.
    pub fn read_from<R: Read>(file: R, len: u64) -> Result<LogInfo, LogError> {
        let mut info = LogInfo::default();
        let mut schemas: BTreeMap<u16, String> = BTreeMap::new();
        let mut slot: BTreeMap<u16, usize> = BTreeMap::new();
        let mut stream: Option<u16> = None;
        let mut in_data = true;
        for (i, rec) in crate::record::records_from(file, len).enumerate() {
            let rec = match rec {
                Ok(r) => r,
                Err(e) if i == 0 => return Err(LogError::NotMcap(e.to_string())),
                Err(e) => {
                    info.damaged = Some(e.to_string());
                    break;
                }
            };
            match rec {
                Record::Header(h) => {
                    info.profile = h.profile;
                    info.library = h.library;
                }
                _ if i == 0 => return Err(LogError::NotMcap("no header record".into())),
                Record::Schema { header, .. } if in_data => {
                    schemas.insert(header.id, header.name);
                }
                Record::Channel(c) if in_data && !slot.contains_key(&c.id) => {
                    if schemas.get(&c.schema_id).map(String::as_str) == Some(INPUT_EVENT) {
                        stream = Some(c.id);
                    }
                    slot.insert(c.id, info.topics.len());
                    info.topics.push(TopicInfo {
                        topic: c.topic,
                        type_name: schemas.get(&c.schema_id).cloned().unwrap_or_default(),
                        count: 0,
                        first_ns: u64::MAX,
                        last_ns: 0,
                    });
                }
                Record::Message { header, data } => {
                    if stream == Some(header.channel_id) {
                        info.input(&data);
                    }
                    if let Some(&s) = slot.get(&header.channel_id) {
                        let t = &mut info.topics[s];
                        t.count += 1;
                        t.first_ns = t.first_ns.min(header.log_time);
                        t.last_ns = t.last_ns.max(header.log_time);
                    }
                    info.messages += 1;
                    info.first_ns = Some(
                        info.first_ns
                            .map_or(header.log_time, |f| f.min(header.log_time)),
                    );
                    info.last_ns = Some(
                        info.last_ns
                            .map_or(header.log_time, |l| l.max(header.log_time)),
                    );
                }
                Record::Metadata(m) if in_data => {
                    info.metadata.insert(m.name, m.metadata);
                }
                Record::Attachment { header, .. } if in_data => info.attachments.push(header.name),
                Record::DataEnd(_) => in_data = false,
                Record::Footer(_) => info.finalized = true,
                _ => {}
            }
        }
        info.input_stream = stream.is_some();
        if !info.input_stream {
            let stats = info
                .metadata
                .get("quadsim.stats")
                .cloned()
                .unwrap_or_default();
            info.inputs = super::legacy::inputs(&stats).unwrap_or_default();
        }
        Ok(info)
    }

    /// A recorded input event (one that does not read is left out).
    fn input(&mut self, data: &[u8]) {
        let e = crate::ros::msgs::from_cdr::<crate::ros::msgs::InputEvent>(data);
        if let Ok(Ok(ev)) = e.map(|e| crate::ros::inputs::decode(&e)) {
            self.inputs.push(ev);
        }
    }

    /// The input events by kind (`kind:count`, sorted), as the `input_events` summary of
    /// `quadsim.stats` counts them.
    pub fn input_counts(&self) -> String {
        let mut counts: BTreeMap<&str, u64> = BTreeMap::new();
        for (_, i) in &self.inputs {
            *counts.entry(crate::ros::inputs::kind_name(i)).or_default() += 1;
        }
        let each: Vec<String> = counts.iter().map(|(k, n)| format!("{k}:{n}")).collect();
        each.join(",")
    }

    /// The vehicles' names, by index: the fleet's (or `vehicle 0`), then each spawned one's.
    fn vehicle_names(&self) -> Vec<String> {
        let config = self
            .metadata
            .get("quadsim")
            .and_then(|m| m.get("config"))
            .and_then(|c| crate::config::Config::from_yaml(c).ok());
        let mut names = match config.filter(|c| c.fleet.named()) {
            Some(c) => c.fleet.names(),
            None => vec!["vehicle 0".to_string()],
        };
        for (_, i) in &self.inputs {
            if let Input::Spawn { name, .. } = i {
                names.push(name.clone());
            }
        }
        names
    }

    fn write_inputs(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let mode = self.metadata.get("quadsim").and_then(|m| m.get("mode"));
        if mode.is_none_or(|m| m == "sim") {
            return Ok(()); // an offline run's only inputs are its scenario's commands
        }
        let from = match self.input_stream {
            true => "input stream",
            false => "closing statistics: a recording from before the input stream",
        };
        if self.inputs.is_empty() {
            return writeln!(
                f,
                "inputs:    no resets, teleports, spawns, deletions or parameter changes ({from})"
            );
        }
        let n = self.inputs.len();
        let events = if n == 1 { "event" } else { "events" };
        writeln!(f, "inputs:    {n} {events} ({from}):")?;
        let names = self.vehicle_names();
        let name = |v: usize| {
            names
                .get(v)
                .cloned()
                .unwrap_or_else(|| format!("vehicle {v}"))
        };
        let spawned = self
            .inputs
            .iter()
            .filter(|(_, i)| matches!(i, Input::Spawn { .. }));
        let mut slot = names.len() - spawned.count();
        for (tick, i) in &self.inputs {
            let what = crate::ros::inputs::describe(i, &name, slot);
            slot += matches!(i, Input::Spawn { .. }) as usize;
            writeln!(f, "  tick {tick}: {what}")?;
        }
        Ok(())
    }

    fn stat(&self, key: &str) -> Option<&str> {
        self.metadata
            .get("quadsim.stats")
            .and_then(|m| m.get(key))
            .map(String::as_str)
    }
}

fn secs(ns: u64) -> f64 {
    ns as f64 * 1e-9
}

impl LogInfo {
    fn write_file(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let state = match (&self.damaged, self.finalized) {
            (Some(why), _) => format!("cut short, damaged tail ({why}); run `quadsim salvage`"),
            (None, true) => "finalized".into(),
            (None, false) => "cut short (no summary); run `quadsim salvage`".into(),
        };
        writeln!(f, "state:     {state}")?;
        writeln!(f, "profile:   {} ({})", self.profile, self.library)?;
        if let (Some(a), Some(b)) = (self.first_ns, self.last_ns) {
            writeln!(
                f,
                "duration:  {:.3} s (log time {:.9} .. {:.9} s)",
                secs(b - a),
                secs(a),
                secs(b)
            )?;
        }
        writeln!(f, "messages:  {}", self.messages)?;
        writeln!(f, "topics:")?;
        let w = self.topics.iter().map(|t| t.topic.len()).max().unwrap_or(0);
        let wt = self
            .topics
            .iter()
            .map(|t| t.type_name.len())
            .max()
            .unwrap_or(0);
        for t in &self.topics {
            let rate = t.rate_hz().map_or("-".into(), |r| format!("{r:.2} Hz"));
            writeln!(
                f,
                "  {:w$}  {:wt$}  {:>8} msgs  {rate}",
                t.topic, t.type_name, t.count
            )?;
        }
        Ok(())
    }

    /// The `quadsim` metadata record, if the recording has one.
    fn meta(&self) -> Option<Meta<'_>> {
        self.metadata.get("quadsim").map(Meta)
    }

    fn write_session(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let Some(m) = self.meta() else {
            return Ok(());
        };
        m.write_session(f)?;
        if m.is_sim() {
            m.write_scenario(f)?;
        }
        m.write_remaps(f)?;
        let config = self
            .metadata
            .get("quadsim")
            .and_then(|m| m.get("config"))
            .and_then(|c| crate::config::Config::from_yaml(c).ok());
        if let Some(c) = config.filter(|c| c.fleet.named()) {
            let names = c.fleet.names();
            writeln!(
                f,
                "fleet:     {} vehicles: {}",
                names.len(),
                names.join(", ")
            )?;
        }
        Ok(())
    }

    fn write_stats(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if !self.metadata.contains_key("quadsim.stats") {
            return writeln!(
                f,
                "timing:    no closing statistics (the session did not finish)"
            );
        }
        if self.meta().is_some_and(|m| m.is_sim()) {
            return self.write_offline_stats(f);
        }
        let s = |k: &str| self.stat(k).unwrap_or("-");
        let us = |k: &str| {
            self.stat(k)
                .and_then(|v| v.parse::<f64>().ok())
                .map_or("-".into(), |v| format!("{:.1} us", v / 1000.0))
        };
        writeln!(f, "timing:    {} ticks; lateness p50 {}, p99 {}, p99.9 {}, max {}; {} late ticks, {} skipped",
            s("ticks"), us("lateness_p50_ns"), us("lateness_p99_ns"), us("lateness_p999_ns"),
            us("lateness_max_ns"), s("late_ticks"), s("skipped"))?;
        writeln!(
            f,
            "commands:  {} accepted, {} rejected; recorder dropped {}",
            s("commands_accepted"),
            s("commands_rejected"),
            s("recorder_dropped")
        )?;
        if let Some(summary) = self.stat("input_events") {
            let summary = if summary.is_empty() { "none" } else { summary };
            writeln!(f, "summary:   input events {summary}")?;
        }
        let changes = self.stat("failsafe_changes").unwrap_or("");
        let period: f64 = self
            .metadata
            .get("quadsim")
            .and_then(|m| m.get("period_ns"))
            .and_then(|p| p.parse().ok())
            .unwrap_or(1e6);
        if changes.is_empty() {
            return writeln!(f, "failsafe:  no events");
        }
        writeln!(f, "failsafe:")?;
        for c in changes.split(',') {
            if let Some((tick, what)) = c.split_once(':') {
                let t = tick.parse::<f64>().unwrap_or(0.0) * period * 1e-9;
                writeln!(f, "  tick {tick} (sim {t:.3} s): {what}")?;
            }
        }
        Ok(())
    }

    /// An offline run's closing statistics: its ticks, saturated and non-finite; it has no
    /// lateness, skipped publications, command checks or failsafe.
    fn write_offline_stats(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let mut parts = Vec::new();
        if let Some(ticks) = self.stat("ticks") {
            let sim = self.stat("sim_time_ns").and_then(|t| t.parse::<u64>().ok());
            parts.push(match sim {
                Some(t) => format!("{ticks} ticks ({:.3} s of sim time)", secs(t)),
                None => format!("{ticks} ticks"),
            });
        }
        for (key, what) in [
            ("saturated_ticks", "saturated"),
            ("non_finite", "non-finite"),
        ] {
            if let Some(n) = self.stat(key) {
                parts.push(format!("{n} {what}"));
            }
        }
        let counts = parts.join(", ");
        writeln!(
            f,
            "timing:    {counts}; no real-time statistics (offline run)"
        )
    }

    /// What `quadsim info` prints: `full` adds the whole recorded config.
    pub fn report(&self, full: bool) -> Report<'_> {
        Report { info: self, full }
    }
}

/// [`LogInfo::report`]: the recording told for a reader.
pub struct Report<'a> {
    info: &'a LogInfo,
    full: bool,
}

impl fmt::Display for Report<'_> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let i = self.info;
        i.write_file(f)?;
        i.write_session(f)?;
        i.write_inputs(f)?;
        i.write_stats(f)?;
        match i.meta() {
            Some(m) => m.write_config(f, self.full),
            None => Ok(()),
        }
    }
}

/// The report without the whole config.
impl fmt::Display for LogInfo {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        self.report(false).fmt(f)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn recording() -> Vec<u8> {
        crate::record::pose_recording(
            1001,
            &[("period_ns", "1000000")],
            &[
                ("ticks", "1000"),
                ("failsafe_changes", "500:Engaged,700:Cleared"),
            ],
        )
    }

    #[test]
    fn counts_rates_and_events_of_a_finalized_file() {
        let info = LogInfo::read(&recording()).unwrap();
        assert!(info.finalized && info.damaged.is_none());
        assert_eq!(info.profile, "ros2");
        assert_eq!(info.messages, 1001);
        let t = &info.topics[0];
        assert_eq!(
            (t.topic.as_str(), t.type_name.as_str(), t.count),
            ("/quad/pose", "geometry_msgs/msg/PoseStamped", 1001)
        );
        assert!((t.rate_hz().unwrap() - 1000.0).abs() < 1e-9);
        let text = info.to_string();
        assert!(text.contains("tick 500 (sim 0.500 s): Engaged"), "{text}");
        assert!(text.contains("duration:  1.000 s"), "{text}");
    }

    #[test]
    fn a_cut_file_is_read_up_to_its_damage() {
        let full = recording();
        let info = LogInfo::read(&full[..full.len() / 2]).unwrap();
        assert!(!info.finalized);
        assert!(info.messages > 0 && info.messages < 1001);
        assert!(info.to_string().contains("quadsim salvage"));
        assert!(LogInfo::read(b"garbage").is_err());
    }

    /// What `info` tells of a recording with this `quadsim` metadata and these closing
    /// statistics (no messages).
    fn told(meta: &[(&str, &str)], stats: &[(&str, &str)], full: bool) -> String {
        let map = |kv: &[(&str, &str)]| -> BTreeMap<String, String> {
            kv.iter()
                .map(|(k, v)| (k.to_string(), v.to_string()))
                .collect()
        };
        let mut info = LogInfo {
            finalized: true,
            ..LogInfo::default()
        };
        info.metadata.insert("quadsim".into(), map(meta));
        if !stats.is_empty() {
            info.metadata.insert("quadsim.stats".into(), map(stats));
        }
        info.report(full).to_string()
    }

    const HOVER: &str =
        "duration: 0.5\ninitial_state: {position: [0, 0, 2], velocity: [1, 0, 0]}\n\
                         commands:\n  - {t: 0.0, mode: rates, u: [9.81, 0, 0, 0]}\n  \
                         - {t: 0.25, mode: rates, u: [9.81, 0, 0, 0.5]}\n";

    fn sim_meta<'a>(config: &'a str, extra: &[(&'a str, &'a str)]) -> Vec<(&'a str, &'a str)> {
        let mut m = vec![
            ("version", "0.1.0"),
            ("mode", "sim"),
            ("config", config),
            ("scenario", HOVER),
            ("period_ns", "1000000"),
            ("seed", "0"),
        ];
        m.extend_from_slice(extra);
        m
    }

    const SIM_STATS: &[(&str, &str)] = &[
        ("ticks", "500"),
        ("sim_time_ns", "500000000"),
        ("saturated_ticks", "3"),
        ("non_finite", "0"),
    ];

    #[test]
    fn a_sim_recording_reads_as_an_offline_run_of_its_scenario() {
        let config = crate::config::Config::embedded_default().to_yaml();
        let extra = [
            ("node", "/quad/quadsim"),
            ("clock", "offline"),
            ("scenario_name", "hover"),
            ("remaps", "/quad/cmd:=/ctl/cmd\n/quad/pose:=/ctl/pose\n"),
        ];
        let text = told(&sim_meta(&config, &extra), SIM_STATS, false);
        let lines: Vec<&str> = text
            .lines()
            .skip_while(|l| !l.starts_with("session:"))
            .collect();
        assert_eq!(
            lines,
            [
                "session:   `quadsim sim` (an offline run): node /quad/quadsim, clock: offline, \
                 period 1000000 ns, seed 0",
                "scenario:  hover: 0.5 s, 2 commands",
                "initial:   position [0, 0, 2] m, attitude [1, 0, 0, 0] (w, x, y, z), \
                 velocity [1, 0, 0] m/s, body rates [0, 0, 0] rad/s",
                "remaps:    /quad/cmd:=/ctl/cmd",
                "           /quad/pose:=/ctl/pose",
                "timing:    500 ticks (0.500 s of sim time), 3 saturated, 0 non-finite; \
                 no real-time statistics (offline run)",
                "config:    the default",
            ],
            "{text}"
        );
    }

    #[test]
    fn a_sim_recording_from_before_node_clock_and_scenario_name_reads() {
        let config = crate::config::Config::embedded_default().to_yaml();
        let text = told(&sim_meta(&config, &[]), SIM_STATS, false);
        assert!(
            text.contains(
                "session:   `quadsim sim` (an offline run): clock: offline, period 1000000 ns, \
                 seed 0\nscenario:  (no name recorded): 0.5 s, 2 commands\n"
            ),
            "{text}"
        );
        assert!(!text.contains("remaps:") && !text.contains(" - "), "{text}");
        let text = told(&[("mode", "sim"), ("scenario", "duration: x")], &[], false);
        assert!(text.contains("scenario:  (no name recorded): recorded, but it does not read"));
        assert!(text.contains("config:    not recorded"), "{text}");
    }

    #[test]
    fn only_the_config_keys_set_are_listed_and_full_adds_the_whole_config() {
        let config = crate::config::Config::embedded_default()
            .overlay_params(&[
                ("airframe.mass".into(), "1.2".into()),
                ("clock".into(), "lockstep".into()),
            ])
            .unwrap()
            .to_yaml();
        let meta = [
            ("mode", "run"),
            ("node", "/quad/quadsim"),
            ("config", &config),
        ];
        let text = told(&meta, &[], false);
        assert!(
            text.ends_with(
                "config:    2 keys differ from the default:\n  \
                 airframe.mass: 1.2 (default 0.8)\n  clock: lockstep (default realtime)\n"
            ),
            "{text}"
        );
        assert!(!text.contains("rate_hz"), "{text}");
        let full = told(&meta, &[], true);
        let (summary, whole) = full
            .split_once("recorded config:\n")
            .expect("the whole config");
        assert_eq!(summary, text);
        let indented: Vec<String> = config.lines().map(|l| format!("  {l}")).collect();
        assert_eq!(whole.lines().collect::<Vec<_>>(), indented);
    }

    #[test]
    fn a_config_this_version_does_not_read_is_said_so() {
        let meta = [
            ("mode", "run"),
            ("config", "quadsim: {ros__parameters: {mass: 1}}"),
        ];
        let text = told(&meta, &[], false);
        assert!(
            text.contains("config:    recorded, but this version does not read it (config: "),
            "{text}"
        );
        assert!(told(&meta, &[], true).contains("\n  quadsim: {ros__parameters: {mass: 1}}\n"));
    }

    fn golden(name: &str) -> String {
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("tests/data/golden")
            .join(name);
        let bytes = std::fs::read(path).unwrap();
        LogInfo::read(&bytes).unwrap().to_string()
    }

    /// The lines from `session:` on.
    fn session_lines(text: &str) -> Vec<&str> {
        text.lines()
            .skip_while(|l| !l.starts_with("session:"))
            .collect()
    }

    #[test]
    fn the_golden_recordings_from_before_the_new_keys_still_read() {
        let sim = golden("sim.mcap");
        assert_eq!(
            session_lines(&sim),
            [
                "session:   `quadsim sim` (an offline run): clock: offline, period 1000000 ns, \
                 seed 0",
                "scenario:  (no name recorded): 0.6 s, 4 commands",
                "initial:   position [0, 0, 2] m, attitude [1, 0, 0, 0] (w, x, y, z), \
                 velocity [0, 0, 0] m/s, body rates [0, 0, 0] rad/s",
                "timing:    600 ticks (0.600 s of sim time), 0 saturated, 0 non-finite; \
                 no real-time statistics (offline run)",
                "config:    the default",
            ],
            "{sim}"
        );
        let lockstep = golden("node_lockstep.mcap");
        let lines = session_lines(&lockstep);
        assert_eq!(
            lines[0],
            "session:   `quadsim run`: node /quad/quadsim, clock: lockstep, period 1000000 ns, \
             seed 0"
        );
        assert_eq!(
            lines[lines.len() - 4..],
            [
                "config:    3 keys differ from the default:",
                "  initial_state.position: [0.0, 0.0, 2.0] (default [0.0, 0.0, 0.0])",
                "  clock: lockstep (default realtime)",
                "  command.initial: hover (default idle)",
            ],
            "{lockstep}"
        );
        let realtime = golden("node_realtime.mcap");
        assert!(realtime.contains("timing:    478 ticks; lateness p50 40.0 us"));
        assert!(realtime.contains("\nconfig:    2 keys differ from the default:\n"));
    }
}
