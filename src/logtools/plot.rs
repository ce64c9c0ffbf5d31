//! `quadsim plot FILE -o out.png [--csv out.csv]`: the seed's five-panel figure against time —
//! position; attitude quaternion; Euler angles in degrees; velocity; body rates — labelled as
//! the seed labels them (its LaTeX names written out: phi, theta, psi, xdot, ...).

use mcap::records::Record;
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::io::Read;

use super::canvas::{Canvas, Rgb, BLACK, GRID, SERIES};
use crate::ros::msgs::{from_cdr, Odometry, PoseStamped, TwistStamped};

#[derive(Debug, thiserror::Error)]
pub enum PlotError {
    #[error("not a readable MCAP: {0}")]
    NotMcap(String),
    #[error("no {0} messages to plot")]
    Empty(String),
    #[error("the figure must be at least 300x300 pixels (asked for {0}x{1})")]
    TooSmall(usize, usize),
}

/// One sample of the seed's plotted columns.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Row {
    pub t: f64,
    pub p: [f64; 3],
    /// w, x, y, z
    pub q: [f64; 4],
    /// roll φ, pitch θ, yaw ψ [deg]
    pub euler_deg: [f64; 3],
    /// world velocity
    pub v: [f64; 3],
    /// body rates p, q, r
    pub w: [f64; 3],
}

pub const CSV_HEADER: &str = "t,x,y,z,qw,qx,qy,qz,roll_deg,pitch_deg,yaw_deg,vx,vy,vz,p,q,r";

/// The seed's `quaternion_to_euler` [rad].
pub fn euler(q: [f64; 4]) -> [f64; 3] {
    let [w, x, y, z] = q;
    [
        (2.0 * (w * x + y * z)).atan2(1.0 - 2.0 * (x * x + y * y)),
        (2.0 * (w * y - z * x)).clamp(-1.0, 1.0).asin(),
        (2.0 * (w * z + x * y)).atan2(1.0 - 2.0 * (y * y + z * z)),
    ]
}

/// The plotted columns at every stamp that has a pose, a twist and an odometry message, of
/// `vehicle` (its name in a fleet: `/<ns>/<vehicle>/pose`) or of the recording's first vehicle.
pub fn rows(bytes: &[u8], vehicle: Option<&str>) -> Result<Vec<Row>, PlotError> {
    rows_from(bytes, bytes.len() as u64, vehicle)
}

/// The namespace of a vehicle's pose topic `topic` (`/quad3` of `/quad3/pose`), if it is one
/// and of `vehicle` (any, when `None`).
fn vehicle_prefix<'a>(topic: &'a str, vehicle: Option<&str>) -> Option<&'a str> {
    let ns = topic.strip_suffix("/pose")?;
    let name = ns.rsplit('/').next()?;
    vehicle.is_none_or(|v| v == name).then_some(ns)
}

/// [`rows`] of the recording streamed from `file` (`len` bytes long): the records pass one
/// chunk at a time; what is kept is the three topics' plotted fields.
pub fn rows_from<R: Read>(file: R, len: u64, vehicle: Option<&str>) -> Result<Vec<Row>, PlotError> {
    let mut ch: BTreeMap<u16, u8> = BTreeMap::new();
    // The plotted vehicle's namespace, from the first of its pose channels.
    let mut prefix: Option<String> = None;
    let mut poses = BTreeMap::new();
    let mut twists = BTreeMap::new();
    let mut odoms = BTreeMap::new();
    for (i, r) in crate::record::records_from(file, len).enumerate() {
        match r {
            Err(e) if i == 0 => return Err(PlotError::NotMcap(e.to_string())),
            Ok(Record::Channel(c)) => {
                if prefix.is_none() {
                    prefix = vehicle_prefix(&c.topic, vehicle).map(str::to_string);
                }
                let Some(ns) = &prefix else { continue };
                let k = ["pose", "twist", "odom"]
                    .iter()
                    .position(|t| c.topic.strip_prefix(ns.as_str()) == Some(&format!("/{t}")));
                if let Some(k) = k {
                    ch.insert(c.id, k as u8);
                }
            }
            Ok(Record::Message { header, data }) => match ch.get(&header.channel_id) {
                Some(0) => {
                    if let Ok(m) = from_cdr::<PoseStamped>(&data) {
                        poses.insert(m.header.stamp.nanos(), m.pose);
                    }
                }
                Some(1) => {
                    if let Ok(m) = from_cdr::<TwistStamped>(&data) {
                        twists.insert(m.header.stamp.nanos(), m.twist.linear);
                    }
                }
                Some(2) => {
                    if let Ok(m) = from_cdr::<Odometry>(&data) {
                        odoms.insert(m.header.stamp.nanos(), m.twist.twist.angular);
                    }
                }
                _ => {}
            },
            Ok(Record::DataEnd(_)) | Err(_) => break,
            Ok(_) => {}
        }
    }
    let t0 = *poses.keys().next().ok_or_else(|| {
        PlotError::Empty(match (&prefix, vehicle) {
            (Some(ns), _) => format!("{ns}/pose"),
            (None, Some(v)) => format!("pose of a vehicle named {v:?}"),
            (None, None) => "pose".into(),
        })
    })?;
    let out: Vec<Row> = poses
        .iter()
        .filter_map(|(t, pose)| {
            let (v, w) = (twists.get(t)?, odoms.get(t)?);
            let (p, o) = (pose.position, pose.orientation);
            let q = [o.w, o.x, o.y, o.z];
            Some(Row {
                t: (t - t0) as f64 * 1e-9,
                p: [p.x, p.y, p.z],
                q,
                euler_deg: euler(q).map(f64::to_degrees),
                v: [v.x, v.y, v.z],
                w: [w.x, w.y, w.z],
            })
        })
        .collect();
    if out.is_empty() {
        return Err(PlotError::Empty("matching pose, twist and odom".into()));
    }
    Ok(out)
}

/// The same columns as CSV (full precision).
pub fn csv(rows: &[Row]) -> String {
    let mut s = String::from(CSV_HEADER);
    s.push('\n');
    for r in rows {
        let cols = [r.t]
            .iter()
            .chain(&r.p)
            .chain(&r.q)
            .chain(&r.euler_deg)
            .chain(&r.v)
            .chain(&r.w)
            .map(|x| format!("{x:?}"))
            .collect::<Vec<_>>()
            .join(",");
        let _ = writeln!(s, "{cols}");
    }
    s
}

/// A "nice" tick step for a span (1, 2 or 5 times a power of ten, about `n` ticks).
fn nice_step(span: f64, n: f64) -> f64 {
    let raw = (span / n).max(1e-12);
    let mag = 10f64.powf(raw.log10().floor());
    [1.0, 2.0, 5.0, 10.0]
        .into_iter()
        .map(|m| m * mag)
        .find(|s| *s >= raw)
        .unwrap_or(10.0 * mag)
}

fn label(x: f64, step: f64) -> String {
    let decimals = (-step.log10().floor()).max(0.0) as usize;
    // A tick at zero reached by repeated addition may be -0.0 or 1e-17: print it as 0.
    let x = if x.abs() < 1e-9 * step { 0.0 } else { x };
    format!("{x:.decimals$}")
}

struct Panel<'a> {
    ylabel: &'a str,
    names: &'a [&'a str],
    series: Vec<Vec<f64>>,
}

/// The figure as a PNG of `width` × `height` pixels.
pub fn figure(rows: &[Row], width: usize, height: usize) -> Result<Vec<u8>, PlotError> {
    if width < 300 || height < 300 {
        return Err(PlotError::TooSmall(width, height));
    }
    let col = |f: &dyn Fn(&Row) -> f64| rows.iter().map(f).collect::<Vec<f64>>();
    let panels = [
        Panel {
            ylabel: "Position [m]",
            names: &["x", "y", "z"],
            series: (0..3).map(|i| col(&|r| r.p[i])).collect(),
        },
        Panel {
            ylabel: "Attitude quaternion",
            names: &["q_w", "q_x", "q_y", "q_z"],
            series: (0..4).map(|i| col(&|r| r.q[i])).collect(),
        },
        Panel {
            ylabel: "Euler angles [deg]",
            names: &["phi", "theta", "psi"],
            series: (0..3).map(|i| col(&|r| r.euler_deg[i])).collect(),
        },
        Panel {
            ylabel: "Velocity [m/s]",
            names: &["xdot", "ydot", "zdot"],
            series: (0..3).map(|i| col(&|r| r.v[i])).collect(),
        },
        Panel {
            ylabel: "Body rate [rad/s]",
            names: &["p", "q", "r"],
            series: (0..3).map(|i| col(&|r| r.w[i])).collect(),
        },
    ];
    let ts = col(&|r| r.t);
    let (t0, t1) = (ts[0], ts[ts.len() - 1].max(ts[0] + 1e-9));
    let mut c = Canvas::new(width, height);
    let (left, right, top, bottom) = (64i64, 12i64, 28i64, 36i64);
    let title = "3D Quadcopter Simulation";
    c.text(
        (width as i64 - Canvas::text_width(title)) / 2,
        8,
        title,
        BLACK,
    );
    let gap = 22i64;
    let ph = (height as i64 - top - bottom - gap * 4) / 5;
    let (x0, x1) = (left, width as i64 - right);
    let xs = |t: f64| x0 + ((t - t0) / (t1 - t0) * (x1 - x0) as f64).round() as i64;
    let tstep = if t1 - t0 <= 20.0 {
        1.0
    } else {
        nice_step(t1 - t0, 10.0)
    };
    for (k, p) in panels.iter().enumerate() {
        let y0 = top + k as i64 * (ph + gap) + 12;
        let y1 = y0 + ph - 12;
        let lo = p
            .series
            .iter()
            .flatten()
            .cloned()
            .fold(f64::INFINITY, f64::min);
        let hi = p
            .series
            .iter()
            .flatten()
            .cloned()
            .fold(f64::NEG_INFINITY, f64::max);
        let (lo, hi) = if hi - lo < 1e-9 {
            (lo - 1.0, hi + 1.0)
        } else {
            (lo, hi)
        };
        let pad = 0.05 * (hi - lo);
        let (lo, hi) = (lo - pad, hi + pad);
        let ys = |v: f64| y1 - ((v - lo) / (hi - lo) * (y1 - y0) as f64).round() as i64;
        let step = nice_step(hi - lo, 4.0);
        let mut v = (lo / step).ceil() * step;
        while v <= hi {
            let y = ys(v);
            c.line((x0, y), (x1, y), GRID);
            let l = label(v, step);
            c.text(x0 - 4 - Canvas::text_width(&l), y - 4, &l, BLACK);
            v += step;
        }
        let mut t = (t0 / tstep).ceil() * tstep;
        while t <= t1 + 1e-9 {
            let x = xs(t);
            c.line((x, y0), (x, y1), GRID);
            if k == panels.len() - 1 {
                let l = label(t, tstep);
                c.text(x - Canvas::text_width(&l) / 2, y1 + 4, &l, BLACK);
            }
            t += tstep;
        }
        c.rect(x0, y0, x1, y1, BLACK);
        c.text(x0, y0 - 12, p.ylabel, BLACK);
        // Every series, decimated to at most two points per pixel column.
        let stride = (rows.len() / (2 * (x1 - x0) as usize).max(1)).max(1);
        for (s, color) in p.series.iter().zip(SERIES) {
            let mut prev: Option<(i64, i64)> = None;
            for i in (0..rows.len()).step_by(stride).chain([rows.len() - 1]) {
                let pt = (xs(ts[i]), ys(s[i]));
                if let Some(a) = prev {
                    c.thick_line(a, pt, color);
                }
                prev = Some(pt);
            }
        }
        // Legend, top right.
        let lw = p
            .names
            .iter()
            .map(|n| Canvas::text_width(n))
            .max()
            .unwrap_or(0)
            + 22;
        let lx = x1 - lw - 6;
        c.fill(
            lx,
            y0 + 3,
            x1 - 4,
            y0 + 5 + 11 * p.names.len() as i64,
            [255; 3],
        );
        for (j, (n, color)) in p.names.iter().zip(SERIES).enumerate() {
            let ly = y0 + 5 + 11 * j as i64;
            let swatch: Rgb = color;
            c.thick_line((lx + 2, ly + 4), (lx + 14, ly + 4), swatch);
            c.text(lx + 18, ly, n, BLACK);
        }
    }
    let xl = "Time [s]";
    c.text(
        (width as i64 - Canvas::text_width(xl)) / 2,
        height as i64 - 14,
        xl,
        BLACK,
    );
    Ok(c.to_png())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn euler_angles_follow_the_seed() {
        let yaw = 1.0f64;
        let q = [(yaw / 2.0).cos(), 0.0, 0.0, (yaw / 2.0).sin()];
        let e = euler(q);
        assert!((e[2] - yaw).abs() < 1e-15 && e[0] == 0.0 && e[1] == 0.0);
        let roll = 0.3f64;
        let e = euler([(roll / 2.0).cos(), (roll / 2.0).sin(), 0.0, 0.0]);
        assert!((e[0] - roll).abs() < 1e-15);
    }

    #[test]
    fn a_fleet_recording_plots_the_vehicle_asked_for() {
        use crate::config::Config;
        use crate::scenario::Scenario;
        let config =
            Config::from_yaml("quadsim:\n  ros__parameters:\n    fleet: {count: 3}\n").unwrap();
        let text = "duration: 0.2\ninitial_state: {position: [0, 0, 2]}\ncommands:\n\
                    - {t: 0.0, mode: rates, u: [9.81, 0, 0, 0]}\n";
        let scenario = Scenario::from_yaml(text).unwrap();
        let out = std::io::Cursor::new(Vec::new());
        let (_, out) =
            crate::runtime::offline::run(&config, &scenario, text, Some(out), |_, _| {}).unwrap();
        let bytes = out.unwrap().into_inner();
        let x0 = |v: Option<&str>| rows(&bytes, v).map(|r| (r.len(), r[0].p[0]));
        // The 2 x 2 grid: quad0 at x = -1, quad1 at x = +1; the first by default.
        assert_eq!(x0(None).unwrap(), (201, -1.0));
        assert_eq!(x0(Some("quad1")).unwrap(), (201, 1.0));
        let e = x0(Some("quad7")).unwrap_err().to_string();
        assert!(e.contains("pose of a vehicle named \"quad7\""), "{e}");
    }

    #[test]
    fn the_png_has_the_asked_size() {
        let rows: Vec<Row> = (0..500)
            .map(|i| {
                let t = i as f64 * 0.01;
                Row {
                    t,
                    p: [t, -t, 2.0],
                    q: [1.0, 0.0, 0.0, 0.0],
                    euler_deg: [0.0, 0.0, t * 10.0],
                    v: [1.0, -1.0, 0.0],
                    w: [0.0, 0.0, t.sin()],
                }
            })
            .collect();
        let png = figure(&rows, 640, 480).unwrap();
        let dec = png::Decoder::new(std::io::Cursor::new(png));
        let reader = dec.read_info().unwrap();
        let info = reader.info();
        assert_eq!((info.width, info.height), (640, 480));
        assert!(figure(&rows, 100, 480).is_err());
        let text = csv(&rows[..2]);
        assert!(text.starts_with(CSV_HEADER));
        assert_eq!(text.lines().count(), 3);
    }

    #[test]
    fn nice_steps() {
        assert_eq!(nice_step(10.0, 4.0), 5.0);
        assert_eq!(nice_step(1.0, 4.0), 0.5);
        assert_eq!(nice_step(0.07, 4.0), 0.02);
    }
}
