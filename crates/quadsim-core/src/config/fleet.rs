//! Config key `fleet`: how many vehicles one node flies, their names, where they spawn and how
//! each may differ. With one vehicle and no names the node is as it always was (its topics
//! under the node's namespace, `/quad/...`); a fleet puts each vehicle's topics under its name
//! (`/quad3/pose`) and its body frame at `<name>/base_link`.

use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

use super::Config;
use crate::dynamics::Airframe;
use crate::keypath::Checker;
use crate::scenario::InitialState;

/// The most vehicles one node flies (`fleet.count`).
pub const MAX_FLEET: usize = 128;

/// Spawn points closer than this [m] coincide (the config's, and a spawned vehicle's).
pub const COINCIDE: f64 = 1e-3;

/// Config key `fleet`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct FleetParams {
    /// Vehicles in the node, 1..=[`MAX_FLEET`]. Default: as many as `names`, else 1.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub count: Option<usize>,
    /// Each vehicle's name (a ROS name token). Default `quad0` … `quad{count-1}`.
    pub names: Vec<String>,
    /// [m] Spacing of the grid the vehicles spawn on, centred on `initial_state`. Default 2.0.
    pub spacing: f64,
    /// Per-vehicle overrides by name: any of `initial_state`'s and `airframe`'s keys.
    pub vehicles: BTreeMap<String, VehicleOverride>,
}

impl Default for FleetParams {
    fn default() -> Self {
        FleetParams {
            count: None,
            names: Vec::new(),
            spacing: 2.0,
            vehicles: BTreeMap::new(),
        }
    }
}

/// What one vehicle changes from the fleet's `initial_state` and `airframe`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct VehicleOverride {
    #[serde(skip_serializing_if = "InitialStateOverride::is_empty")]
    pub initial_state: InitialStateOverride,
    #[serde(skip_serializing_if = "AirframeOverride::is_empty")]
    pub airframe: AirframeOverride,
}

macro_rules! partial {
    ($(#[$m:meta])* $name:ident for $full:ty { $($field:ident: $ty:ty),* $(,)? }) => {
        $(#[$m])*
        #[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
        #[serde(deny_unknown_fields, default)]
        pub struct $name {
            $(
                #[serde(
                    skip_serializing_if = "Option::is_none",
                    deserialize_with = "super::number::lenient"
                )]
                pub $field: Option<$ty>,
            )*
        }

        impl $name {
            fn is_empty(&self) -> bool {
                $(self.$field.is_none())&&*
            }

            /// `base` with the keys given here.
            pub fn apply(&self, base: &$full) -> $full {
                let mut out = base.clone();
                $(if let Some(x) = &self.$field { out.$field = x.clone(); })*
                out
            }
        }
    };
}

partial!(
    /// Keys of `initial_state`; a position given here replaces the vehicle's grid point.
    InitialStateOverride for InitialState {
        position: [f64; 3],
        orientation: [f64; 4],
        velocity: [f64; 3],
        body_rates: [f64; 3],
    }
);

partial!(
    /// Keys of `airframe`.
    AirframeOverride for Airframe {
        mass: f64,
        arm_length: f64,
        drag_ratio: f64,
        inertia: [f64; 3],
        linear_drag: [f64; 3],
    }
);

/// One vehicle of the fleet, resolved: its name, where it starts, its airframe and its seed.
#[derive(Clone, Debug, PartialEq)]
pub struct Member {
    pub name: String,
    pub initial_state: InitialState,
    pub airframe: Airframe,
    /// Its IMU noise seed: `seed` for the first, mixed with the index for the others.
    pub seed: u64,
}

/// SplitMix64's finalizer: distinct, well-spread seeds from consecutive inputs.
fn mix(mut z: u64) -> u64 {
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// Vehicle `index`'s seed in a fleet seeded with `seed` (the first keeps `seed` itself).
pub fn vehicle_seed(seed: u64, index: usize) -> u64 {
    if index == 0 {
        seed
    } else {
        mix(seed.wrapping_add((index as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15)))
    }
}

/// Whether `name` is a ROS name token: letters, digits and `_`, not starting with a digit,
/// no `__`.
pub fn is_ros_token(name: &str) -> bool {
    let mut chars = name.chars();
    matches!(chars.next(), Some(c) if c.is_ascii_alphabetic() || c == '_')
        && name.chars().all(|c| c.is_ascii_alphanumeric() || c == '_')
        && !name.contains("__")
}

impl FleetParams {
    /// The number of vehicles.
    pub fn count(&self) -> usize {
        self.count.unwrap_or(if self.names.is_empty() {
            1
        } else {
            self.names.len()
        })
    }

    /// Whether each vehicle's topics sit under its name (more than one, or names given).
    pub fn named(&self) -> bool {
        self.count() > 1 || !self.names.is_empty()
    }

    /// The vehicles' names (`quad0` … when none are given).
    pub fn names(&self) -> Vec<String> {
        if self.names.is_empty() {
            (0..self.count()).map(|i| format!("quad{i}")).collect()
        } else {
            self.names.clone()
        }
    }

    /// Vehicle `i`'s grid point relative to `initial_state` (x along columns, y along rows,
    /// the grid centred: one vehicle is at `initial_state` itself).
    fn offset(&self, i: usize) -> [f64; 2] {
        let n = self.count().max(1);
        let cols = (n as f64).sqrt().ceil() as usize;
        let rows = n.div_ceil(cols);
        let (r, c) = (i / cols, i % cols);
        let centred = |k: usize, of: usize| (k as f64 - (of - 1) as f64 / 2.0) * self.spacing;
        [centred(c, cols), centred(r, rows)]
    }
}

impl Config {
    /// Every vehicle of the fleet, in index order (call on a validated config).
    pub fn fleet(&self) -> Vec<Member> {
        let f = &self.fleet;
        f.names()
            .into_iter()
            .enumerate()
            .map(|(i, name)| {
                let mut initial = self.initial_state.clone();
                let [dx, dy] = f.offset(i);
                initial.position[0] += dx;
                initial.position[1] += dy;
                let o = f.vehicles.get(&name).cloned().unwrap_or_default();
                Member {
                    initial_state: o.initial_state.apply(&initial),
                    airframe: o.airframe.apply(&self.airframe),
                    seed: vehicle_seed(self.seed, i),
                    name,
                }
            })
            .collect()
    }

    /// The rules of `fleet` (keys under `prefix`); the overridden airframes and initial states
    /// are checked like the fleet's own.
    pub(super) fn check_fleet(&self, c: &mut Checker, prefix: &str) {
        let f = &self.fleet;
        let key = |k: &str| format!("{prefix}.fleet.{k}");
        let n = f.count();
        c.check(
            (1..=MAX_FLEET).contains(&n),
            key("count"),
            format_args!("must be 1..={MAX_FLEET} (got {n})"),
        );
        if let (Some(count), false) = (f.count, f.names.is_empty()) {
            c.check(
                count == f.names.len(),
                key("count"),
                format_args!(
                    "must equal the number of fleet.names (got {count}, {} names)",
                    f.names.len()
                ),
            );
        }
        for (i, name) in f.names.iter().enumerate() {
            c.check(
                is_ros_token(name),
                key(&format!("names[{i}]")),
                format_args!(
                    "must be a ROS name: letters, digits and _, not starting with a digit, \
                     no __ (got {name:?})"
                ),
            );
            if let Some(j) = f.names[..i].iter().position(|m| m == name) {
                c.check(
                    false,
                    key(&format!("names[{i}]")),
                    format_args!("duplicates names[{j}] ({name:?})"),
                );
            }
        }
        c.positive(&key("spacing"), f.spacing);
        if !(1..=MAX_FLEET).contains(&n) {
            return;
        }
        let names = f.names();
        for (name, o) in &f.vehicles {
            let k = key(&format!("vehicles.{name}"));
            if !names.contains(name) {
                c.check(
                    false,
                    k,
                    format_args!("no vehicle is named {name:?} (the fleet: {names:?})"),
                );
                continue;
            }
            if !o.airframe.is_empty() {
                super::validate::check_airframe(
                    c,
                    &format!("{k}.airframe"),
                    &o.airframe.apply(&self.airframe),
                );
            }
            if !o.initial_state.is_empty() {
                let s = o.initial_state.apply(&self.initial_state);
                s.check(c, &format!("{k}.initial_state"));
            }
        }
        if !(f.spacing.is_finite() && f.spacing > 0.0) {
            return;
        }
        let members = self.fleet();
        for (i, a) in members.iter().enumerate() {
            for b in &members[..i] {
                let at = |m: &Member| nalgebra::Vector3::from(m.initial_state.position);
                let d = (at(a) - at(b)).norm();
                c.check(
                    d >= COINCIDE || d.is_nan(),
                    key("vehicles"),
                    format_args!(
                        "{} and {} spawn at the same point {:?}",
                        b.name, a.name, a.initial_state.position
                    ),
                );
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn config(fleet: &str) -> Result<Config, String> {
        Config::from_yaml(&format!(
            "quadsim:\n  ros__parameters:\n    fleet: {fleet}\n"
        ))
        .map_err(|e| e.to_string())
    }

    #[test]
    fn one_vehicle_without_names_is_not_a_named_fleet() {
        let c = Config::default();
        assert_eq!(c.fleet.count(), 1);
        assert!(!c.fleet.named());
        let m = c.fleet();
        assert_eq!(m.len(), 1);
        assert_eq!(m[0].initial_state, c.initial_state);
        assert_eq!(m[0].seed, c.seed);
        assert_eq!(m[0].airframe, c.airframe);
    }

    #[test]
    fn a_fleet_spawns_on_a_centred_grid_with_default_names() {
        let c = config("{count: 4, spacing: 3.0}").unwrap();
        assert!(c.fleet.named());
        let m = c.fleet();
        let names: Vec<_> = m.iter().map(|m| m.name.as_str()).collect();
        assert_eq!(names, ["quad0", "quad1", "quad2", "quad3"]);
        let p: Vec<[f64; 3]> = m.iter().map(|m| m.initial_state.position).collect();
        assert_eq!(
            p,
            [
                [-1.5, -1.5, 0.0],
                [1.5, -1.5, 0.0],
                [-1.5, 1.5, 0.0],
                [1.5, 1.5, 0.0]
            ]
        );
        // Three in a 2 x 2 grid, the centre of the grid at initial_state.
        let c = config("{count: 3}").unwrap();
        assert_eq!(c.fleet()[2].initial_state.position, [-1.0, 1.0, 0.0]);
    }

    #[test]
    fn names_set_the_count_and_overrides_change_one_vehicle() {
        let c = config(
            "{names: [a, b], vehicles: {b: {initial_state: {position: [5, 0, 1]}, \
             airframe: {mass: 1.5}}}}",
        )
        .unwrap();
        assert_eq!(c.fleet.count(), 2);
        let m = c.fleet();
        assert_eq!(m[1].initial_state.position, [5.0, 0.0, 1.0]);
        assert_eq!(m[1].airframe.mass, 1.5);
        assert_eq!(m[1].airframe.arm_length, c.airframe.arm_length);
        assert_eq!(m[0].airframe, c.airframe);
        assert_eq!(m[0].initial_state.position, [-1.0, 0.0, 0.0]);
        // A named fleet of one is named.
        assert!(config("{names: [solo]}").unwrap().fleet.named());
        // Integers stand for floats, in a file and in a -p override alike.
        let c = config("{count: 2, vehicles: {quad1: {airframe: {mass: 2, inertia: [1, 1, 2]}}}}")
            .unwrap();
        assert_eq!(c.fleet()[1].airframe.mass, 2.0);
        let c = Config::default()
            .overlay_params(&[
                ("fleet.count".into(), "2".into()),
                (
                    "fleet.vehicles".into(),
                    "{quad1: {airframe: {mass: 3}}}".into(),
                ),
            ])
            .unwrap();
        assert_eq!(c.fleet()[1].airframe.mass, 3.0);
        // The recording's config reads back the same.
        assert_eq!(Config::from_yaml(&c.to_yaml()).unwrap(), c);
    }

    #[test]
    fn seeds_differ_per_vehicle_and_repeat() {
        let c = config("{count: 10}").unwrap();
        let seeds: Vec<u64> = c.fleet().iter().map(|m| m.seed).collect();
        let mut unique = seeds.clone();
        unique.sort_unstable();
        unique.dedup();
        assert_eq!(unique.len(), 10);
        assert_eq!(
            seeds,
            config("{count: 10}")
                .unwrap()
                .fleet()
                .iter()
                .map(|m| m.seed)
                .collect::<Vec<_>>()
        );
        assert_eq!(seeds[0], c.seed);
    }

    #[test]
    fn bad_fleets_name_the_key_and_the_rule() {
        let cases = [
            ("{count: 0}", "fleet.count: must be 1..=128 (got 0)"),
            ("{count: 129}", "fleet.count: must be 1..=128"),
            (
                "{count: 3, names: [a, b]}",
                "fleet.count: must equal the number of fleet.names",
            ),
            ("{names: [a, b, a]}", "fleet.names[2]: duplicates names[0]"),
            ("{names: [a, 3d]}", "fleet.names[1]: must be a ROS name"),
            ("{names: [a, 'x/y']}", "fleet.names[1]: must be a ROS name"),
            ("{names: [a__b]}", "fleet.names[0]: must be a ROS name"),
            (
                "{count: 2, vehicles: {quad7: {airframe: {mass: 1}}}}",
                "fleet.vehicles.quad7: no vehicle is named \"quad7\"",
            ),
            (
                "{count: 2, vehicles: {quad1: {airframe: {mass: -1}}}}",
                "fleet.vehicles.quad1.airframe.mass: must be > 0",
            ),
            (
                "{count: 2, vehicles: {quad1: {initial_state: {orientation: [2, 0, 0, 0]}}}}",
                "fleet.vehicles.quad1.initial_state.orientation: must be a unit quaternion",
            ),
            ("{count: 2, spacing: 0}", "fleet.spacing: must be > 0"),
            (
                "{count: 2, vehicles: {quad1: {initial_state: {position: [-1, 0, 0]}}}}",
                "fleet.vehicles: quad0 and quad1 spawn at the same point",
            ),
            ("{count: 2, colour: red}", "colour"),
            (
                "{count: 2, vehicles: {quad1: {airframe: {inertia: [1, 2]}}}}",
                "inertia",
            ),
        ];
        for (fleet, want) in cases {
            let err = config(fleet).expect_err(fleet);
            assert!(err.contains(want), "{fleet}: {err}");
        }
    }

    #[test]
    fn ros_tokens() {
        for ok in ["quad3", "_a", "Team_B1"] {
            assert!(is_ros_token(ok), "{ok}");
        }
        for bad in ["", "3quad", "a-b", "a b", "a__b", "a/b", "é"] {
            assert!(!is_ros_token(bad), "{bad}");
        }
    }
}
