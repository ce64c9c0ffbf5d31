//! What the subcommands share: the config they load (with the ROS arguments' parameters), the
//! node's names and the default name of a recording.

use anyhow::{Context, Result};
use std::path::{Path, PathBuf};
use std::time::SystemTime;

use quadsim::config::Config;
use quadsim::files::FromFile;
use quadsim::ros::args::RosArgs;
use quadsim::ros::topics::absolute_namespace;

/// `YYYYmmddTHHMMSSZ` for a recording's default name.
pub fn utc_stamp(t: SystemTime) -> String {
    let secs = t
        .duration_since(SystemTime::UNIX_EPOCH)
        .map_or(0, |d| d.as_secs()) as i64;
    let (days, rem) = (secs.div_euclid(86_400), secs.rem_euclid(86_400));
    // Civil date from days since 1970-01-01 (Howard Hinnant's algorithm).
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z - era * 146_097;
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = doy - (153 * mp + 2) / 5 + 1;
    let m = if mp < 10 { mp + 3 } else { mp - 9 };
    let y = yoe + era * 400 + (m <= 2) as i64;
    format!(
        "{y:04}{m:02}{d:02}T{:02}{:02}{:02}Z",
        rem / 3600,
        rem % 3600 / 60,
        rem % 60
    )
}

pub fn load_config(path: Option<&Path>) -> Result<Config> {
    Ok(match path {
        Some(p) => Config::from_file(p)?,
        None => Config::embedded_default(),
    })
}

/// The config of `--config` (or the embedded default) with the ROS arguments' params files
/// and `-p` for the node `node` laid over it, in that order; and `use_sim_time` as they set it.
pub fn layered_config(path: Option<&Path>, ros: &RosArgs, node: &str) -> Result<(Config, bool)> {
    let mut cfg = load_config(path)?;
    let mut files = Vec::new();
    for f in &ros.params_files {
        let text = std::fs::read_to_string(f)
            .with_context(|| format!("cannot read params file {}", f.display()))?;
        cfg = cfg
            .overlay_params_file(&text)
            .with_context(|| format!("params file {}", f.display()))?;
        files.push(text);
    }
    let params = ros.params_for(node);
    cfg = cfg.overlay_params(&params)?;
    let files: Vec<&str> = files.iter().map(String::as_str).collect();
    let use_sim_time = quadsim::config::use_sim_time(&files, &params).unwrap_or(false);
    Ok((cfg, use_sim_time))
}

/// The node's namespace (absolute) and name under the ROS arguments (`-r __ns:=`,
/// `-r __node:=`), `default_ns` and `default_name` where they say nothing; a bad name is refused.
pub fn node_names(ros: &RosArgs, default_ns: &str, default_name: &str) -> Result<(String, String)> {
    let ns = ros.namespace(default_name).unwrap_or(default_ns);
    quadsim::ros::remap::expand(ns, "/", default_name)
        .map_err(|why| anyhow::anyhow!("--ros-args: -r __ns:={ns}: the namespace {why}"))?;
    let name = ros.node_name(default_name).unwrap_or(default_name);
    let ok = !name.is_empty()
        && !name.starts_with(|c: char| c.is_ascii_digit())
        && name.chars().all(|c| c.is_ascii_alphanumeric() || c == '_');
    anyhow::ensure!(
        ok,
        "--ros-args: -r __node:={name}: a node name is letters, digits and '_', not starting with a digit"
    );
    Ok((absolute_namespace(ns), name.to_string()))
}

/// `dir/quadsim_<UTC timestamp>.mcap`, named for now.
pub fn default_recording(dir: &Path) -> PathBuf {
    dir.join(format!("quadsim_{}.mcap", utc_stamp(SystemTime::now())))
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::time::Duration;

    #[test]
    fn utc_stamp_formats_civil_time() {
        let t = SystemTime::UNIX_EPOCH + Duration::from_secs(1_781_326_714);
        assert_eq!(utc_stamp(t), "20260613T045834Z");
        assert_eq!(utc_stamp(SystemTime::UNIX_EPOCH), "19700101T000000Z");
        // 2000-02-29 (a leap day) 12:00:00.
        assert_eq!(
            utc_stamp(SystemTime::UNIX_EPOCH + Duration::from_secs(951_825_600)),
            "20000229T120000Z"
        );
    }
}
