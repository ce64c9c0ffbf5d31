//! `quadsim plot FILE -o out.png|out.svg [--csv out.csv]`: the seed's five-panel figure against
//! time — position; attitude quaternion; Euler angles in degrees; velocity; body rates — with
//! the series named as the seed names them (its LaTeX names written out: phi, theta, psi, xdot,
//! ...).
//!
//! The figure is drawn with `plotters` into an SVG (text measured with the embedded DejaVu
//! Sans): a title naming the recording's file and the vehicle plotted, a title per panel, axis labels with units, a light grid and each panel's legend to
//! the right of its data. `-o x.svg` writes that SVG; any other name gets it rasterized by
//! `resvg` (anti-aliased, on white, the same font) into a PNG of exactly `--size`.

use mcap::records::Record;
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::io::Read;
use std::path::Path;
use std::sync::{Arc, OnceLock};

use plotters::coord::ranged1d::{DefaultFormatting, KeyPointHint};
use plotters::coord::types::RangedCoordf64;
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};
use resvg::{tiny_skia, usvg};

use crate::ros::msgs::{from_cdr, Odometry, PoseStamped, TwistStamped};

#[derive(Debug, thiserror::Error)]
pub enum PlotError {
    #[error("not a readable MCAP: {0}")]
    NotMcap(String),
    #[error("no {0} messages to plot")]
    Empty(String),
    #[error("the figure must be at least 300x300 pixels (asked for {0}x{1})")]
    TooSmall(usize, usize),
    #[error("cannot load the plot font: {0}")]
    Font(String),
    #[error("cannot draw the figure: {0}")]
    Draw(String),
    #[error("cannot read back the figure's SVG: {0}")]
    Svg(String),
    #[error("cannot rasterize the figure: {0}")]
    Raster(String),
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

/// One vehicle's samples, and what the recording calls it.
#[derive(Clone, Debug, PartialEq)]
pub struct Flight {
    /// Its name in a fleet (`quad3`), else its topics' namespace (`/quad`).
    pub vehicle: String,
    pub rows: Vec<Row>,
}

/// The plotted columns at every stamp that has a pose, a twist and an odometry message, of
/// `vehicle` (its name in a fleet: `/<ns>/<vehicle>/pose`) or of the recording's first vehicle.
pub fn flight(bytes: &[u8], vehicle: Option<&str>) -> Result<Flight, PlotError> {
    flight_from(bytes, bytes.len() as u64, vehicle)
}

/// Whether the `quadsim` metadata `m` is of a fleet (whose vehicles go by their names).
fn is_fleet(m: &BTreeMap<String, String>) -> bool {
    let config = m.get("config").map(|c| crate::config::Config::from_yaml(c));
    config.is_some_and(|c| c.is_ok_and(|c| c.fleet.named()))
}

/// What to call the vehicle whose topics are under `ns`: its name in a fleet, else `ns`.
fn vehicle_label(ns: &str, fleet: bool) -> String {
    match ns.rsplit('/').next() {
        Some(name) if fleet => name.to_string(),
        _ => ns.to_string(),
    }
}

/// The namespace of a vehicle's pose topic `topic` (`/quad3` of `/quad3/pose`), if it is one
/// and of `vehicle` (any, when `None`).
fn vehicle_prefix<'a>(topic: &'a str, vehicle: Option<&str>) -> Option<&'a str> {
    let ns = topic.strip_suffix("/pose")?;
    let name = ns.rsplit('/').next()?;
    vehicle.is_none_or(|v| v == name).then_some(ns)
}

/// [`flight`] of the recording streamed from `file` (`len` bytes long): the records pass one
/// chunk at a time; what is kept is the three topics' plotted fields.
pub fn flight_from<R: Read>(file: R, len: u64, vehicle: Option<&str>) -> Result<Flight, PlotError> {
    let mut ch: BTreeMap<u16, u8> = BTreeMap::new();
    let mut fleet = false;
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
            Ok(Record::Metadata(m)) if m.name == "quadsim" => fleet = is_fleet(&m.metadata),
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
    let ns = prefix.unwrap_or_default();
    Ok(Flight {
        vehicle: vehicle_label(&ns, fleet),
        rows: out,
    })
}

/// The figure's title: the recording's file name and the vehicle plotted (`sim.mcap: quad0`).
pub fn title(file: &Path, vehicle: &str) -> String {
    let name = file.file_name().map_or_else(
        || file.display().to_string(),
        |n| n.to_string_lossy().into(),
    );
    format!("{name}: {vehicle}")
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

/// What `-o` asks for: the SVG itself, or it rasterized to a PNG.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Format {
    Svg,
    Png,
}

impl Format {
    /// SVG for a path ending in `.svg`, PNG for one ending in `.png` (any case); `None` for
    /// any other name (a `.jpg` would otherwise get PNG bytes under its name).
    pub fn of_path(path: &Path) -> Option<Self> {
        match path.extension().and_then(|e| e.to_str()) {
            Some(e) if e.eq_ignore_ascii_case("svg") => Some(Format::Svg),
            Some(e) if e.eq_ignore_ascii_case("png") => Some(Format::Png),
            _ => None,
        }
    }
}

/// The figure of `width` × `height` pixels under `title`, encoded as `format`.
pub fn figure(
    rows: &[Row],
    title: &str,
    width: usize,
    height: usize,
    format: Format,
) -> Result<Vec<u8>, PlotError> {
    let svg = svg(rows, title, width, height)?;
    match format {
        Format::Svg => Ok(svg.into_bytes()),
        Format::Png => png(&svg, width, height),
    }
}

/// The finest "nice" tick step (1, 2 or 5 times a power of ten) that puts at most
/// `max_ticks` ticks in `lo..=hi`, or the coarsest that puts two there where that leaves one.
fn tick_step(lo: f64, hi: f64, max_ticks: usize) -> f64 {
    let span = (hi - lo).max(1e-12);
    let mut mag = 10f64.powf(span.log10().floor() - 2.0);
    let mut two = None;
    loop {
        for m in [1.0, 2.0, 5.0] {
            let step = m * mag;
            let n = ticks(lo, hi, step).len();
            if n <= max_ticks {
                return if n >= 2 { step } else { two.unwrap_or(step) };
            }
            two = Some(step);
        }
        mag *= 10.0;
    }
}

/// A tick label: as many decimals as the step needs, and a true minus sign.
fn label(x: f64, step: f64) -> String {
    let decimals = (-step.log10().floor()).max(0.0) as usize;
    // A tick at zero reached by repeated addition may be -0.0 or 1e-17: print it as 0.
    let x = if x.abs() < 1e-9 * step { 0.0 } else { x };
    format!("{x:.decimals$}").replace('-', "\u{2212}")
}

/// The multiples of `step` within `lo..=hi`.
fn ticks(lo: f64, hi: f64, step: f64) -> Vec<f64> {
    let first = (lo / step - 1e-9).ceil() as i64;
    let last = (hi / step + 1e-9).floor() as i64;
    (first..=last).map(|k| k as f64 * step).collect()
}

/// A linear axis over `range` whose ticks (and grid lines) are `ticks`.
/// The ticks sit mid-pixel, so that 1 px grid lines are sharp.
#[derive(Clone)]
struct Axis {
    range: RangedCoordf64,
    step: f64,
    ticks: Vec<f64>,
}

impl Axis {
    /// From `lo` to `hi`, ticked every `step`.
    fn new(lo: f64, hi: f64, step: f64) -> Self {
        Axis {
            range: (lo..hi).into(),
            step,
            ticks: ticks(lo, hi, step),
        }
    }
}

impl Ranged for Axis {
    type FormatOption = DefaultFormatting;
    type ValueType = f64;
    fn map(&self, value: &f64, limit: (i32, i32)) -> i32 {
        let p = self.range.map(value, limit);
        if !self.ticks.contains(value) {
            return p;
        }
        // Mid-pixel, staying within the axis (where plotters still labels a tick).
        let (lo, hi) = (limit.0.min(limit.1), limit.0.max(limit.1));
        let p = snap(p);
        if p > hi {
            p - SUB as i32
        } else if p < lo {
            p + SUB as i32
        } else {
            p
        }
    }
    fn key_points<Hint: KeyPointHint>(&self, _: Hint) -> Vec<f64> {
        self.ticks.clone()
    }
    fn range(&self) -> std::ops::Range<f64> {
        self.range.range()
    }
}

/// Series colours (matplotlib's first four: blue, orange, green, red).
const SERIES: [RGBColor; 4] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
];
const INK: RGBColor = RGBColor(25, 25, 25);
const GRID: RGBColor = RGBColor(225, 225, 225);
const FRAME: RGBColor = RGBColor(90, 90, 90);

/// plotters' text size is 1.24 × the CSS font size its SVG writes: the factor to ask for a
/// font of `px` pixels.
const PLOTTERS_EM: f64 = 1.24;

/// DejaVu Sans at `px` CSS pixels, in `color`.
fn font(px: f64, color: RGBColor) -> TextStyle<'static> {
    FontDesc::new(FontFamily::SansSerif, px * PLOTTERS_EM, FontStyle::Normal).color(&color)
}

/// Registers the embedded DejaVu Sans as plotters' sans-serif (text is measured with it).
fn ensure_font() -> Result<(), PlotError> {
    static DONE: OnceLock<Result<(), String>> = OnceLock::new();
    DONE.get_or_init(|| {
        plotters::style::register_font("sans-serif", FontStyle::Normal, dejavu::sans::regular())
            .map_err(|_| "the embedded DejaVu Sans does not parse".to_string())
    })
    .clone()
    .map_err(PlotError::Font)
}

/// plotters puts everything at whole units of its backend: the SVG's user unit is 1/SUB of a
/// pixel, so lines and text keep sub-pixel positions (no stair steps along slow slopes).
const SUB: u32 = 4;

/// Text, line and gap sizes for a figure, in SVG units (1/[`SUB`] px): text grows with the
/// figure's height (and shrinks for a narrow one), never below 11 px.
struct Sizes {
    title: f64,
    label: f64,
    tick: f64,
    /// Series lines: 1.5 to 2 px.
    line: u32,
    /// Grid and frame: 1 px.
    hair: u32,
    pad: i32,
}

impl Sizes {
    fn for_figure(width: usize, height: usize) -> Self {
        let px = SUB as f64;
        let label = (0.017 * height as f64).min(0.022 * width as f64).max(11.0);
        Sizes {
            title: 1.25 * label * px,
            label: label * px,
            tick: (0.88 * label).max(11.0) * px,
            line: ((label / 10.0).clamp(1.5, 2.0) * px).round() as u32,
            hair: SUB,
            pad: (0.6 * label * px) as i32,
        }
    }
}

/// One panel: its title, the y axis's label, and its named series (one value per row).
struct Panel {
    title: &'static str,
    ylabel: &'static str,
    names: &'static [&'static str],
    series: Vec<Vec<f64>>,
}

/// The panel titles, top to bottom.
pub const PANEL_TITLES: [&str; 5] = [
    "Position",
    "Attitude quaternion",
    "Euler angles",
    "Velocity",
    "Body rates",
];

fn panels(rows: &[Row]) -> [Panel; 5] {
    let col = |f: &dyn Fn(&Row) -> f64| rows.iter().map(f).collect::<Vec<f64>>();
    let [p, q, e, v, w] = PANEL_TITLES;
    [
        Panel {
            title: p,
            ylabel: "Position [m]",
            names: &["x", "y", "z"],
            series: (0..3).map(|i| col(&|r| r.p[i])).collect(),
        },
        Panel {
            title: q,
            ylabel: "q [-]",
            names: &["q_w", "q_x", "q_y", "q_z"],
            series: (0..4).map(|i| col(&|r| r.q[i])).collect(),
        },
        Panel {
            title: e,
            ylabel: "Angle [deg]",
            names: &["phi", "theta", "psi"],
            series: (0..3).map(|i| col(&|r| r.euler_deg[i])).collect(),
        },
        Panel {
            title: v,
            ylabel: "Velocity [m/s]",
            names: &["xdot", "ydot", "zdot"],
            series: (0..3).map(|i| col(&|r| r.v[i])).collect(),
        },
        Panel {
            title: w,
            ylabel: "Rate [rad/s]",
            names: &["p", "q", "r"],
            series: (0..3).map(|i| col(&|r| r.w[i])).collect(),
        },
    ]
}

impl Panel {
    /// The y axis: the data's range, with at most `max_ticks` "nice" ticks.
    fn y_axis(&self, max_ticks: usize) -> Axis {
        let (lo, hi) = y_range(&self.series);
        Axis::new(lo, hi, tick_step(lo, hi, max_ticks))
    }
}

/// The y range of a panel: its data's, padded by 5 %, at least ±1 about a constant.
fn y_range(series: &[Vec<f64>]) -> (f64, f64) {
    let values = || series.iter().flatten().copied().filter(|v| v.is_finite());
    let lo = values().fold(f64::INFINITY, f64::min);
    let hi = values().fold(f64::NEG_INFINITY, f64::max);
    if !lo.is_finite() {
        return (-1.0, 1.0);
    }
    if hi - lo < 1e-9 {
        return (lo - 1.0, hi + 1.0);
    }
    let pad = 0.05 * (hi - lo);
    (lo - pad, hi + pad)
}

/// The points of `(ts, ys)` to draw over `columns` pixel columns: all of them when few; else,
/// per column, its first, lowest, highest and last sample (so no peak is lost).
fn decimate(ts: &[f64], ys: &[f64], columns: usize) -> Vec<(f64, f64)> {
    let n = ts.len().min(ys.len());
    if n <= 4 * columns.max(1) {
        return (0..n).map(|i| (ts[i], ys[i])).collect();
    }
    let per = n.div_ceil(columns.max(1));
    let mut out = Vec::with_capacity(4 * columns);
    for start in (0..n).step_by(per) {
        let end = (start + per).min(n);
        let by = |a: &usize, b: &usize| ys[*a].total_cmp(&ys[*b]);
        let lo = (start..end).min_by(by).unwrap_or(start);
        let hi = (start..end).max_by(by).unwrap_or(start);
        let mut keep = [start, lo, hi, end - 1];
        keep.sort_unstable();
        let mut last = None;
        for i in keep {
            if last != Some(i) {
                out.push((ts[i], ys[i]));
                last = Some(i);
            }
        }
    }
    out
}

fn draw_err(e: impl std::fmt::Display) -> PlotError {
    PlotError::Draw(e.to_string())
}

type Area<'a> = DrawingArea<SVGBackend<'a>, Shift>;

/// The figure as an SVG document of `width` × `height` pixels, under `title`.
pub fn svg(rows: &[Row], title: &str, width: usize, height: usize) -> Result<String, PlotError> {
    if width < 300 || height < 300 {
        return Err(PlotError::TooSmall(width, height));
    }
    if rows.is_empty() {
        return Err(PlotError::Empty("matching pose, twist and odom".into()));
    }
    ensure_font()?;
    let mut out = String::new();
    {
        let size = (SUB * width as u32, SUB * height as u32);
        let root = SVGBackend::with_string(&mut out, size).into_drawing_area();
        root.fill(&WHITE).map_err(draw_err)?;
        draw_figure(&root, rows, title, &Sizes::for_figure(width, height))?;
        root.present().map_err(draw_err)?;
    }
    // Shown at width x height: the view box keeps the finer units.
    let drawn = format!(
        r#"<svg width="{}" height="{}" "#,
        SUB as usize * width,
        SUB as usize * height
    );
    if !out.starts_with(&drawn) {
        return Err(PlotError::Draw(
            "plotters wrote an unexpected <svg> header".into(),
        ));
    }
    Ok(out.replacen(
        &drawn,
        &format!(r#"<svg width="{width}" height="{height}" "#),
        1,
    ))
}

/// The figure's `title` and the five panels, stacked, sharing the time axis (labelled at the
/// bottom), each with its legend to the right of its data.
fn draw_figure(root: &Area, rows: &[Row], title: &str, s: &Sizes) -> Result<(), PlotError> {
    let (w, h) = root.dim_in_pixel();
    let (w, h) = (w as i32, h as i32);
    // Whole pixels, so that the panels' own units snap to pixels too.
    let whole = |u: i32| u - u.rem_euclid(SUB as i32);
    let title_h = whole((2.2 * s.title) as i32);
    let time_axis_h = (1.2 * s.tick + 2.0 * s.label) as i32 + s.pad;
    let panel_h = whole((h - title_h - time_axis_h) / 5);
    let breaks: Vec<i32> = (0..5).map(|k| title_h + k * panel_h).collect();
    let areas = root.split_by_breakpoints::<i32, i32, _, _>([], breaks);
    let centre = Pos::new(HPos::Center, VPos::Center);
    let title_px = title_size(root, title, w - 2 * s.pad, s)?;
    areas[0]
        .draw(&Text::new(
            title,
            (w / 2, title_h / 2),
            font(title_px, INK).pos(centre),
        ))
        .map_err(draw_err)?;
    let ts: Vec<f64> = rows.iter().map(|r| r.t).collect();
    let (t0, t1) = (ts[0], ts[ts.len() - 1].max(ts[0] + 1e-9));
    let panels = panels(rows);
    // Up to five y ticks, fewer where the plots are too short for them.
    let y_ticks = ((panel_h - margin_top(s)) as f64 / (2.0 * s.tick)).clamp(2.0, 5.0) as usize;
    let axes: Vec<Axis> = panels.iter().map(|p| p.y_axis(y_ticks)).collect();
    // Where a y axis's label is taller than a panel, the units go into the titles instead.
    let mut compact = false;
    for p in &panels {
        let (len, _) = root
            .estimate_text_size(p.ylabel, &font(s.label, INK))
            .map_err(draw_err)?;
        compact |= len as i32 > panel_h - s.pad;
    }
    let y_area = y_label_area(root, &axes, s, compact)?;
    let plot_w = (w - y_area - legend_width(s) - 2 * s.pad).max(SUB as i32);
    let t = Axis::new(
        t0,
        t1,
        tick_step(
            t0,
            t1,
            (plot_w as f64 / (3.0 * s.tick)).clamp(2.0, 12.0) as usize,
        ),
    );
    for (k, ((p, y), area)) in panels.iter().zip(axes).zip(&areas[1..]).enumerate() {
        let time_axis_h = if k == 4 { time_axis_h } else { 0 };
        let layout = Layout {
            ts: &ts,
            t: t.clone(),
            y_area,
            time_axis_h,
            plot_w,
            compact,
        };
        draw_panel(area, p, y, &layout, s)?;
    }
    Ok(())
}

/// The title's font size: [`Sizes::title`], smaller where `title` would be wider than `room`.
fn title_size(root: &Area, title: &str, room: i32, s: &Sizes) -> Result<f64, PlotError> {
    let (len, _) = root
        .estimate_text_size(title, &font(s.title, INK))
        .map_err(draw_err)?;
    let len = len.max(1) as f64;
    Ok(s.title * (room as f64 / len).min(1.0))
}

/// What the panels share: the time axis, and the widths that line their plots up.
struct Layout<'a> {
    ts: &'a [f64],
    t: Axis,
    /// The y axes' label area.
    y_area: i32,
    /// The time axis's label area: none but under the bottom panel.
    time_axis_h: i32,
    plot_w: i32,
    /// No y axis labels: their units follow the titles.
    compact: bool,
}

/// The legend's width: a line swatch and the longest name, with padding.
fn legend_width(s: &Sizes) -> i32 {
    (6.5 * s.label) as i32
}

/// The width of the y axes' label areas, the same for all panels so that their plots line up:
/// the longest tick label, its gap to the axis and (unless `compact`) the rotated axis label.
fn y_label_area(root: &Area, axes: &[Axis], s: &Sizes, compact: bool) -> Result<i32, PlotError> {
    let style = font(s.tick, INK);
    let mut widest = 0;
    for y in axes {
        for v in &y.ticks {
            let (w, _) = root
                .estimate_text_size(&label(*v, y.step), &style)
                .map_err(draw_err)?;
            widest = widest.max(w as i32);
        }
    }
    let desc = if compact {
        s.pad
    } else {
        (1.8 * s.label) as i32
    };
    Ok(widest + 2 * tick_gap(s) + desc)
}

/// Half the gap between a tick label and its axis (plotters leaves twice the tick length).
fn tick_gap(s: &Sizes) -> i32 {
    (0.3 * s.tick) as i32
}

/// `p` as the middle of a pixel (1 px lines there are sharp), in units from a pixel's edge.
fn snap(p: i32) -> i32 {
    let sub = SUB as i32;
    p - p.rem_euclid(sub) + sub / 2
}

/// The room above a panel's plot, for its title.
fn margin_top(s: &Sizes) -> i32 {
    (2.3 * s.label) as i32
}

fn draw_panel(area: &Area, p: &Panel, y: Axis, l: &Layout, s: &Sizes) -> Result<(), PlotError> {
    let (w, _) = area.dim_in_pixel();
    let (chart_area, _) = area.split_horizontally(w as i32 - legend_width(s));
    let y_step = y.step;
    let mut chart = ChartBuilder::on(&chart_area)
        .margin_top(margin_top(s))
        .margin_left(s.pad)
        .margin_right(s.pad)
        .x_label_area_size(l.time_axis_h)
        .y_label_area_size(l.y_area)
        .build_cartesian_2d(l.t.clone(), y)
        .map_err(draw_err)?;
    let t_label = |t: &f64| label(*t, l.t.step);
    let y_label = |v: &f64| label(*v, y_step);
    chart
        .configure_mesh()
        .bold_line_style(GRID.stroke_width(s.hair))
        .light_line_style(TRANSPARENT)
        // No axis lines or tick marks: the frame and the grid stand for them.
        .axis_style(TRANSPARENT)
        .set_all_tick_mark_size(tick_gap(s))
        .x_label_style(font(s.tick, INK))
        .y_label_style(font(s.tick, INK))
        .x_label_formatter(&t_label)
        .y_label_formatter(&y_label)
        .axis_desc_style(font(s.label, INK))
        .x_desc(if l.time_axis_h > 0 { "Time [s]" } else { "" })
        .y_desc(if l.compact { "" } else { p.ylabel })
        .draw()
        .map_err(draw_err)?;
    let columns = (l.plot_w / SUB as i32).max(1) as usize;
    for (ys, color) in p.series.iter().zip(SERIES) {
        let line = LineSeries::new(decimate(l.ts, ys, columns), color.stroke_width(s.line));
        chart.draw_series(line).map_err(draw_err)?;
    }
    // The plotting area in `area`'s units.
    let (xr, yr) = chart.plotting_area().get_pixel_range();
    let (ax, ay) = area.get_base_pixel();
    let (x0, x1, y0, y1) = (xr.start - ax, xr.end - ax, yr.start - ay, yr.end - ay);
    let (fx0, fx1, fy0, fy1) = (snap(x0), snap(x1 - 1), snap(y0), snap(y1 - 1));
    let corners = vec![(fx0, fy0), (fx1, fy0), (fx1, fy1), (fx0, fy1), (fx0, fy0)];
    // A path, not a `Rectangle`: plotters' SVG writes no stroke width for rectangles.
    let frame = PathElement::new(corners, FRAME.stroke_width(s.hair));
    area.draw(&frame).map_err(draw_err)?;
    let title_at = ((x0 + x1) / 2, y0 - (0.5 * s.label) as i32);
    let title = match (l.compact, p.ylabel.rfind('[')) {
        (true, Some(i)) => format!("{} {}", p.title, &p.ylabel[i..]),
        _ => p.title.to_string(),
    };
    area.draw(&Text::new(
        title,
        title_at,
        font(s.label, INK).pos(Pos::new(HPos::Center, VPos::Bottom)),
    ))
    .map_err(draw_err)?;
    draw_legend(area, p.names, (x1 + s.pad, y0..y1), s)
}

/// The series' names, each after a swatch of its colour, at `x` from the top of the plot
/// spanning `plot` down (or, where it is too short, as far up into the panel as needed).
fn draw_legend(
    area: &Area,
    names: &[&str],
    (x, plot): (i32, std::ops::Range<i32>),
    s: &Sizes,
) -> Result<(), PlotError> {
    let swatch = (1.6 * s.label) as i32;
    let (_, h) = area.dim_in_pixel();
    let n = names.len() as f64;
    let row_h = (1.5 * s.label).min(h as f64 / n).max(1.1 * s.label);
    let y = plot.start.min(plot.end - (n * row_h) as i32).max(0);
    for (j, (name, color)) in names.iter().zip(SERIES).enumerate() {
        let yj = y + (row_h * (j as f64 + 0.5)) as i32;
        let line = PathElement::new(
            vec![(x, yj), (x + swatch, yj)],
            color.stroke_width(s.line * 3 / 2),
        );
        area.draw(&line).map_err(draw_err)?;
        let text = font(s.label, INK).pos(Pos::new(HPos::Left, VPos::Center));
        area.draw(&Text::new(*name, (x + swatch + s.pad, yj), text))
            .map_err(draw_err)?;
    }
    Ok(())
}

/// usvg's options: fonts from the embedded DejaVu Sans only, which is also the sans-serif
/// family plotters names (and the default).
fn svg_options() -> usvg::Options<'static> {
    static FONTS: OnceLock<Arc<usvg::fontdb::Database>> = OnceLock::new();
    let db = FONTS.get_or_init(|| {
        let mut db = usvg::fontdb::Database::new();
        db.load_font_data(dejavu::sans::regular().to_vec());
        db.set_sans_serif_family(DEJAVU);
        Arc::new(db)
    });
    usvg::Options {
        font_family: DEJAVU.into(),
        fontdb: Arc::clone(db),
        ..usvg::Options::default()
    }
}

const DEJAVU: &str = "DejaVu Sans";

/// `svg` rasterized (anti-aliased, on white) into a PNG of exactly `width` × `height`.
fn png(svg: &str, width: usize, height: usize) -> Result<Vec<u8>, PlotError> {
    let tree =
        usvg::Tree::from_str(svg, &svg_options()).map_err(|e| PlotError::Svg(e.to_string()))?;
    let mut pixmap = tiny_skia::Pixmap::new(width as u32, height as u32)
        .ok_or_else(|| PlotError::Raster(format!("cannot allocate {width}x{height} pixels")))?;
    pixmap.fill(tiny_skia::Color::WHITE);
    let size = tree.size();
    let scale = tiny_skia::Transform::from_scale(
        width as f32 / size.width(),
        height as f32 / size.height(),
    );
    resvg::render(&tree, scale, &mut pixmap.as_mut());
    pixmap
        .encode_png()
        .map_err(|e| PlotError::Raster(e.to_string()))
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

    /// The recording of a 0.2 s offline run under `config` (its YAML), named as `run` would be.
    fn sim_recording(config: &str) -> Vec<u8> {
        use crate::config::Config;
        use crate::runtime::offline::{self, SimNames};
        use crate::scenario::Scenario;
        let config = Config::from_yaml(config).unwrap();
        let text = "duration: 0.2\ninitial_state: {position: [0, 0, 2]}\ncommands:\n\
                    - {t: 0.0, mode: rates, u: [9.81, 0, 0, 0]}\n";
        let scenario = Scenario::from_yaml(text).unwrap();
        let out = std::io::Cursor::new(Vec::new());
        let names = SimNames::default_for(&config);
        let (_, out) =
            offline::run(&config, &scenario, text, &names, Some(out), |_, _| {}).unwrap();
        out.unwrap().into_inner()
    }

    #[test]
    fn a_fleet_recording_plots_the_vehicle_asked_for() {
        let bytes = sim_recording("quadsim:\n  ros__parameters:\n    fleet: {count: 3}\n");
        let x0 =
            |v: Option<&str>| flight(&bytes, v).map(|f| (f.vehicle, f.rows.len(), f.rows[0].p[0]));
        // The 2 x 2 grid: quad0 at x = -1, quad1 at x = +1; the first by default.
        assert_eq!(x0(None).unwrap(), ("quad0".into(), 201, -1.0));
        assert_eq!(x0(Some("quad1")).unwrap(), ("quad1".into(), 201, 1.0));
        let e = x0(Some("quad7")).unwrap_err().to_string();
        assert!(e.contains("pose of a vehicle named \"quad7\""), "{e}");
    }

    #[test]
    fn one_vehicle_goes_by_its_namespace_and_the_title_names_the_file() {
        let bytes = sim_recording("quadsim:\n  ros__parameters:\n    seed: 1\n");
        let f = flight(&bytes, None).unwrap();
        assert_eq!((f.vehicle.as_str(), f.rows.len()), ("/quad", 201));
        assert_eq!(flight(&bytes, Some("quad")).unwrap().vehicle, "/quad");
        let title = title(Path::new("/tmp/runs/sim.mcap"), &f.vehicle);
        assert_eq!(title, "sim.mcap: /quad");
        let svg = svg(&f.rows, &title, 640, 720).unwrap();
        assert!(svg.contains(">\nsim.mcap: /quad\n</text>"));
    }

    #[test]
    fn a_long_title_is_shrunk_to_fit_the_figure() {
        ensure_font().unwrap();
        let (w, h) = (300, 400);
        let mut out = String::new();
        let root = SVGBackend::with_string(&mut out, (SUB * w, SUB * h)).into_drawing_area();
        let s = Sizes::for_figure(w as usize, h as usize);
        let room = (SUB * w) as i32 - 2 * s.pad;
        assert_eq!(
            title_size(&root, "a.mcap: /quad", room, &s).unwrap(),
            s.title
        );
        let long = "a_recording_with_a_long_name_2026-12-24.mcap: quad17";
        let px = title_size(&root, long, room, &s).unwrap();
        assert!(px < 0.7 * s.title, "{px} vs {}", s.title);
        let (len, _) = root.estimate_text_size(long, &font(px, INK)).unwrap();
        assert!(len as i32 <= room + SUB as i32, "{len} > {room}");
    }

    const TITLE: &str = "yaw.mcap: /quad";

    /// A 10 s yaw manoeuvre, sampled at `n` points: yaw eases to 1 rad while the vehicle
    /// holds 2 m with small, decaying roll and pitch wobbles.
    fn yaw_run(n: usize) -> Vec<Row> {
        (0..n)
            .map(|i| {
                let t = 10.0 * i as f64 / (n - 1) as f64;
                let yaw = 0.5 * (1.0 - (std::f64::consts::PI * t / 10.0).cos());
                let wobble = 0.02 * (-0.3 * t).exp();
                let (roll, pitch) = (wobble * (3.0 * t).sin(), wobble * (2.0 * t).cos());
                let (cr, sr) = ((roll / 2.0).cos(), (roll / 2.0).sin());
                let (cp, sp) = ((pitch / 2.0).cos(), (pitch / 2.0).sin());
                let (cy, sy) = ((yaw / 2.0).cos(), (yaw / 2.0).sin());
                let q = [
                    cr * cp * cy + sr * sp * sy,
                    sr * cp * cy - cr * sp * sy,
                    cr * sp * cy + sr * cp * sy,
                    cr * cp * sy - sr * sp * cy,
                ];
                let yaw_rate =
                    0.05 * std::f64::consts::PI * (std::f64::consts::PI * t / 10.0).sin();
                Row {
                    t,
                    p: [
                        0.05 * (0.7 * t).sin(),
                        0.03 * (0.5 * t).cos(),
                        2.0 - 0.01 * t.sin(),
                    ],
                    q,
                    euler_deg: euler(q).map(f64::to_degrees),
                    v: [
                        0.035 * (0.7 * t).cos(),
                        -0.015 * (0.5 * t).sin(),
                        -0.01 * t.cos(),
                    ],
                    w: [
                        3.0 * wobble * (3.0 * t).cos(),
                        -2.0 * wobble * (2.0 * t).sin(),
                        yaw_rate,
                    ],
                }
            })
            .collect()
    }

    fn raster(svg: &str, w: usize, h: usize) -> tiny_skia::Pixmap {
        let png = png(svg, w, h).expect("the SVG rasterizes");
        tiny_skia::Pixmap::decode_png(&png).expect("the PNG decodes")
    }

    /// The figure's SVG with every `<text>` element cut out.
    fn without_text(svg: &str) -> String {
        let mut out = String::new();
        let mut rest = svg;
        while let Some(a) = rest.find("<text") {
            out.push_str(&rest[..a]);
            let end = rest[a..].find("</text>").expect("a closed <text>");
            rest = &rest[a + end + "</text>".len()..];
        }
        out + rest
    }

    #[test]
    fn the_svg_has_the_panel_titles_as_text() {
        let svg = svg(&yaw_run(2001), TITLE, 900, 800).expect("an SVG");
        assert!(svg.starts_with("<svg"), "{}", &svg[..60]);
        for t in PANEL_TITLES.iter().chain(&[TITLE, "Time [s]", "psi"]) {
            assert!(svg.contains(&format!(">\n{t}\n</text>")), "no text {t:?}");
        }
        assert!(svg.matches("<text").count() > 40);
        assert!(svg.contains(r#"font-family="sans-serif""#));
        // Decimated: 16 series of at most 4 points per pixel column, not 16 x 2001.
        assert!(svg.len() < 400_000, "{} bytes", svg.len());
    }

    #[test]
    fn the_figure_follows_the_output_name() {
        let rows = yaw_run(500);
        assert_eq!(Format::of_path(Path::new("a/b.SVG")), Some(Format::Svg));
        assert_eq!(Format::of_path(Path::new("b.png")), Some(Format::Png));
        assert_eq!(Format::of_path(Path::new("b.PNG")), Some(Format::Png));
        assert_eq!(Format::of_path(Path::new("b")), None);
        assert_eq!(Format::of_path(Path::new("x.jpg")), None);
        let svg = figure(&rows, TITLE, 640, 480, Format::Svg).expect("an SVG");
        assert!(svg.starts_with(b"<svg"));
        let png = figure(&rows, TITLE, 640, 480, Format::Png).expect("a PNG");
        let img = tiny_skia::Pixmap::decode_png(&png).expect("the PNG decodes");
        assert_eq!((img.width(), img.height()), (640, 480));
        let e = figure(&rows, TITLE, 100, 480, Format::Png).expect_err("too small");
        assert!(e.to_string().contains("at least 300x300"), "{e}");
        let text = csv(&rows[..2]);
        assert!(text.starts_with(CSV_HEADER));
        assert_eq!(text.lines().count(), 3);
    }

    #[test]
    fn the_png_is_exactly_the_asked_size_on_white() {
        for (w, h) in [(300, 300), (641, 719), (1200, 1400)] {
            let img = raster(&svg(&yaw_run(300), TITLE, w, h).expect("an SVG"), w, h);
            assert_eq!((img.width() as usize, img.height() as usize), (w, h));
            let corner = img.pixel(0, 0).expect("a corner pixel");
            assert_eq!(
                (corner.red(), corner.green(), corner.blue(), corner.alpha()),
                (255, 255, 255, 255)
            );
        }
    }

    #[test]
    fn the_png_is_anti_aliased() {
        let img = raster(
            &svg(&yaw_run(2001), TITLE, 900, 800).expect("an SVG"),
            900,
            800,
        );
        // Anti-aliased edges blend each series colour with white: many distinct colours, and
        // many grey levels between the text's ink and the background.
        let colours: std::collections::HashSet<[u8; 3]> = img
            .pixels()
            .iter()
            .map(|p| [p.red(), p.green(), p.blue()])
            .collect();
        assert!(colours.len() > 500, "{} colours", colours.len());
        let greys: std::collections::HashSet<u8> = img
            .pixels()
            .iter()
            .filter(|p| p.red() == p.green() && p.green() == p.blue())
            .map(|p| p.red())
            .filter(|v| (40..=215).contains(v))
            .collect();
        assert!(greys.len() > 20, "{} grey levels", greys.len());
    }

    #[test]
    fn the_png_has_the_text_in_the_font() {
        let (w, h) = (900, 800);
        let svg = svg(&yaw_run(500), TITLE, w, h).expect("an SVG");
        let with = raster(&svg, w, h);
        let bare = raster(&without_text(&svg), w, h);
        // The figure title's band: dark ink with text, none without.
        let title_h = (2.2 * Sizes::for_figure(w, h).title) as u32 / SUB;
        let dark = |img: &tiny_skia::Pixmap| {
            (0..title_h)
                .flat_map(|y| (0..w as u32).map(move |x| (x, y)))
                .filter(|&(x, y)| img.pixel(x, y).is_some_and(|p| p.red() < 100))
                .count()
        };
        assert!(dark(&with) > 300, "{} dark title pixels", dark(&with));
        assert_eq!(dark(&bare), 0);
        let changed = with
            .pixels()
            .iter()
            .zip(bare.pixels())
            .filter(|(a, b)| a != b)
            .count();
        assert!(changed > 5_000, "{changed} pixels of text");
    }

    #[test]
    fn decimation_keeps_the_peaks() {
        let ts: Vec<f64> = (0..10_000).map(|i| i as f64).collect();
        let mut ys = vec![0.0; 10_000];
        ys[4321] = 5.0;
        ys[8765] = -3.0;
        let d = decimate(&ts, &ys, 100);
        assert!(d.len() <= 400 && d.contains(&(4321.0, 5.0)) && d.contains(&(8765.0, -3.0)));
        assert!(d.windows(2).all(|p| p[0].0 < p[1].0));
        assert_eq!((d[0], d[d.len() - 1]), ((0.0, 0.0), (9999.0, 0.0)));
        assert_eq!(decimate(&ts[..10], &ys[..10], 100).len(), 10);
    }

    /// Writes figures to look at into the temporary folder: `plot_check.png` and `.svg`
    /// (1200x1400), `plot_check_small.png` (640x720) and `plot_check_tiny.png` (300x300):
    /// `cargo test --lib plot::tests::sample -- --ignored`.
    #[test]
    #[ignore]
    fn sample_figures() {
        let rows = yaw_run(10_001);
        for (name, w, h, f) in [
            ("plot_check.png", 1200, 1400, Format::Png),
            ("plot_check_small.png", 640, 720, Format::Png),
            ("plot_check.svg", 1200, 1400, Format::Svg),
            ("plot_check_tiny.png", 300, 300, Format::Png),
        ] {
            let bytes = figure(&rows, TITLE, w, h, f).expect("a figure");
            std::fs::write(std::env::temp_dir().join(name), bytes).expect("written");
        }
    }

    #[test]
    fn nice_steps() {
        assert_eq!(tick_step(0.0, 10.0, 11), 1.0);
        assert_eq!(tick_step(0.0, 10.0, 5), 5.0);
        assert_eq!(tick_step(-0.1, 2.1, 5), 0.5);
        assert_eq!(tick_step(-0.04, 0.037, 3), 0.02);
        assert_eq!(tick_step(-0.04, 0.037, 5), 0.02);
        assert_eq!(tick_step(-3.0, 63.0, 5), 20.0);
        assert_eq!(ticks(-0.12, 1.05, 0.5), vec![0.0, 0.5, 1.0]);
        assert_eq!(label(-1e-17, 0.5), "0.0");
        assert_eq!(label(-0.02, 0.01), "\u{2212}0.02");
    }
}
