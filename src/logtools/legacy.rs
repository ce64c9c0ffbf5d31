//! The inputs of a node recording made before the input stream (no `input_events` channel):
//! its resets, teleports, spawns and deletions, kept then only as text in the closing
//! `quadsim.stats` record (`reset_ticks`, `entity_states`, `fleet_changes`), as the engine's
//! input events, in the order the session applied them at a boundary (spawns, resets,
//! teleports, deletions). Only `resim` and `info` of old files read these.

use nalgebra::{Quaternion, Vector3};

use crate::dynamics::RigidBody;
use crate::engine::Input;

/// Why a `quadsim.stats` entry does not read: (key, its value, the entry, what it should be).
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[error("metadata `quadsim.stats` has {key} = {value:?}: {entry:?} is not {form}")]
pub struct LegacyError {
    pub key: &'static str,
    pub value: String,
    pub entry: String,
    pub form: &'static str,
}

/// A body as `px py pz qw qx qy qz vx vy vz wx wy wz`.
fn parse_body(text: &str) -> Option<RigidBody> {
    let xs: Vec<f64> = text
        .split(' ')
        .map(|x| x.parse().ok())
        .collect::<Option<_>>()?;
    let [px, py, pz, qw, qx, qy, qz, vx, vy, vz, wx, wy, wz] = xs[..] else {
        return None;
    };
    Some(RigidBody {
        p: Vector3::new(px, py, pz),
        q: Quaternion::new(qw, qx, qy, qz),
        v: Vector3::new(vx, vy, vz),
        w: Vector3::new(wx, wy, wz),
    })
}

/// `reset_ticks`: `tick` (vehicle 0) or `tick:vehicle`, comma-separated.
fn resets(text: &str) -> Result<Vec<(u64, Input)>, LegacyError> {
    let bad = |e: &str| LegacyError {
        key: "reset_ticks",
        value: text.to_string(),
        entry: e.to_string(),
        form: "a tick (or tick:vehicle)",
    };
    text.split(',')
        .filter(|e| !e.is_empty())
        .map(|e| {
            let (tick, v) = e.split_once(':').unwrap_or((e, "0"));
            let tick = tick.parse().map_err(|_| bad(e))?;
            let v = v.parse().map_err(|_| bad(e))?;
            Ok((tick, Input::Reset(Some(v))))
        })
        .collect()
}

/// `entity_states`: `tick:vehicle:<13 numbers>`, `;`-separated.
fn teleports(text: &str) -> Result<Vec<(u64, Input)>, LegacyError> {
    text.split(';')
        .filter(|e| !e.is_empty())
        .map(|e| {
            let bad = || LegacyError {
                key: "entity_states",
                value: text.to_string(),
                entry: e.to_string(),
                form: "tick:vehicle:<13 numbers>",
            };
            let mut parts = e.splitn(3, ':');
            let tick = parts.next().and_then(|t| t.parse().ok()).ok_or_else(bad)?;
            let vehicle = parts.next().and_then(|v| v.parse().ok()).ok_or_else(bad)?;
            let body = parts.next().and_then(parse_body).ok_or_else(bad)?;
            Ok((tick, Input::SetBody { vehicle, body }))
        })
        .collect()
}

/// `fleet_changes`: `tick:spawn:vehicle:name:<13 numbers>` or `tick:delete:vehicle`,
/// `;`-separated.
fn fleet_changes(text: &str) -> Result<Vec<(u64, Input)>, LegacyError> {
    text.split(';')
        .filter(|e| !e.is_empty())
        .map(|e| {
            let bad = || LegacyError {
                key: "fleet_changes",
                value: text.to_string(),
                entry: e.to_string(),
                form: "tick:spawn:vehicle:name:<13 numbers> or tick:delete:vehicle",
            };
            let mut parts = e.splitn(5, ':');
            let tick = parts.next().and_then(|t| t.parse().ok()).ok_or_else(bad)?;
            let kind = parts.next().ok_or_else(bad)?;
            let vehicle: usize = parts.next().and_then(|v| v.parse().ok()).ok_or_else(bad)?;
            match kind {
                "delete" => Ok((tick, Input::Delete(vehicle))),
                "spawn" => Ok((
                    tick,
                    Input::Spawn {
                        name: parts.next().ok_or_else(bad)?.to_string(),
                        initial: parts.next().and_then(parse_body).ok_or_else(bad)?,
                    },
                )),
                _ => Err(bad()),
            }
        })
        .collect()
}

/// The inputs `stats` (a `quadsim.stats` record) holds, in the order they apply: by tick, and
/// at one tick the spawns, the resets, the teleports, then the deletions.
pub fn inputs(
    stats: &std::collections::BTreeMap<String, String>,
) -> Result<Vec<(u64, Input)>, LegacyError> {
    let get = |k: &str| stats.get(k).map_or("", String::as_str);
    let mut all = Vec::new();
    let changes = fleet_changes(get("fleet_changes"))?;
    let (spawns, deletions): (Vec<_>, Vec<_>) = changes
        .into_iter()
        .partition(|(_, i)| matches!(i, Input::Spawn { .. }));
    for (rank, list) in [
        spawns,
        resets(get("reset_ticks"))?,
        teleports(get("entity_states"))?,
        deletions,
    ]
    .into_iter()
    .enumerate()
    {
        all.extend(list.into_iter().map(|(t, i)| (t, rank, i)));
    }
    // Stable: each kind keeps its recorded order.
    all.sort_by_key(|(t, rank, _)| (*t, *rank));
    Ok(all.into_iter().map(|(t, _, i)| (t, i)).collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn stats(kv: &[(&str, &str)]) -> std::collections::BTreeMap<String, String> {
        kv.iter()
            .map(|(k, v)| (k.to_string(), v.to_string()))
            .collect()
    }

    #[test]
    fn a_boundary_applies_spawns_resets_teleports_then_deletions() {
        let body = "1.0 2.0 3.0 1.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.5";
        let s = stats(&[
            ("reset_ticks", "3,3:1,7:12"),
            ("entity_states", &format!("3:1:{body}")),
            (
                "fleet_changes",
                &format!("3:delete:0;3:spawn:2:late:{body};9:delete:2"),
            ),
        ]);
        let got = inputs(&s).unwrap();
        let kinds: Vec<(u64, &str)> = got
            .iter()
            .map(|(t, i)| (*t, crate::ros::inputs::kind_name(i)))
            .collect();
        assert_eq!(
            kinds,
            [
                (3, "spawn"),
                (3, "reset"),
                (3, "reset"),
                (3, "set_entity_state"),
                (3, "delete"),
                (7, "reset"),
                (9, "delete")
            ]
        );
        assert_eq!(got[1].1, Input::Reset(Some(0)));
        assert_eq!(got[2].1, Input::Reset(Some(1)));
        let Input::SetBody { vehicle: 1, body } = got[3].1 else {
            panic!("{:?}", got[3])
        };
        assert_eq!(body.w.z.to_bits(), 0.5f64.to_bits());
        assert!(inputs(&stats(&[])).unwrap().is_empty());
    }

    #[test]
    fn a_bad_entry_is_named_with_its_key() {
        let e = inputs(&stats(&[("reset_ticks", "5,x")])).unwrap_err();
        assert_eq!((e.key, e.entry.as_str()), ("reset_ticks", "x"));
        let e = inputs(&stats(&[("entity_states", "3:0:1 2")])).unwrap_err();
        assert_eq!(e.entry, "3:0:1 2");
        let e = inputs(&stats(&[("fleet_changes", "3:warp:1")])).unwrap_err();
        assert_eq!(e.key, "fleet_changes");
        assert!(e.to_string().contains("tick:delete:vehicle"), "{e}");
    }
}
