//! Vehicles that come and go at run time (ROS 2 Simulation Interfaces' `SpawnEntity` and
//! `DeleteEntity`): a spawned vehicle takes the next slot and starts at the tick boundary where
//! it is asked for (its first messages are the next tick's); a deleted one keeps its slot,
//! inactive (never stepped, published or recorded again), so that every index — commands,
//! resets, teleports, recordings — keeps meaning the same vehicle. Each change is kept for the
//! recording, so that resim spawns and deletes at the same boundaries.

use super::entity::{format_body, parse_body};
use super::{vehicle, Engine, VehicleSpec};
use crate::dynamics::RigidBody;
use crate::time::SimTime;

/// A change of the fleet at the boundary before tick `tick` + 1.
#[derive(Clone, Debug, PartialEq)]
pub enum FleetChange {
    /// Vehicle `vehicle` (the next slot) named `name` started at `initial`.
    Spawned {
        tick: u64,
        vehicle: usize,
        name: String,
        initial: RigidBody,
    },
    Deleted {
        tick: u64,
        vehicle: usize,
    },
}

impl FleetChange {
    pub fn tick(&self) -> u64 {
        match self {
            FleetChange::Spawned { tick, .. } | FleetChange::Deleted { tick, .. } => *tick,
        }
    }
}

impl Engine {
    /// Starts `spec` as a new vehicle now, between two ticks; returns its index. Its seed,
    /// airframe and frames are the spec's; its watchdog and motors start as every vehicle's
    /// do (`command.initial`).
    pub fn spawn(&mut self, spec: &VehicleSpec) -> usize {
        let v = self.vehicles.len();
        let config = &self.spec.config;
        let mut veh = vehicle::Vehicle::of(spec, config, self.spec.watchdog.clone());
        let t = SimTime::from_tick(self.tick, self.period_ns);
        let out = veh.start(t, true, self.dt);
        let mut m = vehicle::messages(spec, config, self.dt);
        m.update(self.stamp(self.tick), &out);
        self.vehicles.push(veh);
        self.states.push(m);
        self.active.push(true);
        self.tf_all.push(vehicle::transform(spec));
        if self.spec.markers_every.is_some() {
            self.markers.add(&spec.look());
        }
        if self.spec.vehicle_statuses {
            self.report.add_vehicle(&self.spec.node_name, &spec.name, v);
        }
        self.rebuild_tf();
        self.fleet_changes.push(FleetChange::Spawned {
            tick: self.tick,
            vehicle: v,
            name: spec.name.clone(),
            initial: spec.initial,
        });
        v
    }

    /// Removes vehicle `v` now: it is no longer stepped, published or recorded; false if there
    /// is no such vehicle, or it was deleted before.
    pub fn delete(&mut self, v: usize) -> bool {
        if !self.is_active(v) {
            return false;
        }
        self.active[v] = false;
        self.report.remove_vehicle(v);
        self.rebuild_tf();
        self.fleet_changes.push(FleetChange::Deleted {
            tick: self.tick,
            vehicle: v,
        });
        true
    }

    /// Whether vehicle `v` exists and was not deleted.
    pub fn is_active(&self, v: usize) -> bool {
        self.active.get(v).copied().unwrap_or(false)
    }

    /// Every vehicle's slot: active or deleted.
    pub fn active(&self) -> &[bool] {
        &self.active
    }

    /// The spawns and deletions so far, in order.
    pub fn fleet_changes(&self) -> &[FleetChange] {
        &self.fleet_changes
    }

    /// /tf's transforms: one per active vehicle, in index order (allocates: a spawn or a
    /// deletion only).
    pub(super) fn rebuild_tf(&mut self) {
        self.tf.transforms = self
            .tf_all
            .iter()
            .zip(&self.active)
            .filter(|(_, a)| **a)
            .map(|(t, _)| t.clone())
            .collect();
        self.update_tf();
    }
}

/// The changes of [`Engine::fleet_changes`] for `quadsim.stats`: `tick:spawn:vehicle:name:<13
/// numbers>` and `tick:delete:vehicle`, separated by `;`.
pub fn format_fleet_changes(changes: &[FleetChange]) -> String {
    changes
        .iter()
        .map(|c| match c {
            FleetChange::Spawned {
                tick,
                vehicle,
                name,
                initial,
            } => format!("{tick}:spawn:{vehicle}:{name}:{}", format_body(initial)),
            FleetChange::Deleted { tick, vehicle } => format!("{tick}:delete:{vehicle}"),
        })
        .collect::<Vec<_>>()
        .join(";")
}

/// Reads what [`format_fleet_changes`] wrote; the entry that does not read, on error.
pub fn parse_fleet_changes(text: &str) -> Result<Vec<FleetChange>, String> {
    text.split(';')
        .filter(|e| !e.is_empty())
        .map(|e| {
            let bad = || e.to_string();
            let mut parts = e.splitn(5, ':');
            let tick = parts.next().and_then(|t| t.parse().ok()).ok_or_else(bad)?;
            let kind = parts.next().ok_or_else(bad)?;
            let vehicle = parts.next().and_then(|v| v.parse().ok()).ok_or_else(bad)?;
            match kind {
                "delete" => Ok(FleetChange::Deleted { tick, vehicle }),
                "spawn" => Ok(FleetChange::Spawned {
                    tick,
                    vehicle,
                    name: parts.next().ok_or_else(bad)?.to_string(),
                    initial: parts.next().and_then(parse_body).ok_or_else(bad)?,
                }),
                _ => Err(bad()),
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::Config;
    use crate::engine::{EngineSpec, Inputs, Tick, VehicleCommand};

    fn fleet(n: usize) -> (Config, Engine) {
        let mut c = Config::default();
        c.fleet.count = Some(n);
        c.initial_state.position = [0.0, 0.0, 3.0];
        let e = Engine::new(
            EngineSpec::node(&c, 0, "/quadsim"),
            &VehicleSpec::fleet(&c),
            &Inputs::default(),
        );
        (c, e)
    }

    fn step(e: &mut Engine, n: usize) {
        for _ in 0..n {
            assert!(matches!(e.tick(&Inputs::default()), Tick::Stepped(_)));
        }
    }

    #[test]
    fn a_spawned_vehicle_flies_from_the_next_tick_and_a_deleted_one_stops() {
        let (c, mut e) = fleet(2);
        step(&mut e, 10);
        let spec = VehicleSpec {
            name: "late".into(),
            initial: RigidBody::at_rest(nalgebra::Vector3::new(5.0, 5.0, 0.0)),
            body_frame: "late/base_link".into(),
            ..VehicleSpec::fleet(&c)[0].clone()
        };
        assert_eq!(e.spawn(&spec), 2);
        assert_eq!(e.output().tf.map(|t| t.transforms.len()), Some(3));
        let climb = Inputs {
            commands: vec![VehicleCommand {
                vehicle: 2,
                msg: crate::msg::Command {
                    mode: 0,
                    u: [15.0, 0.0, 0.0, 0.0],
                    ..Default::default()
                },
            }],
            ..Inputs::default()
        };
        let Tick::Stepped(o) = e.tick(&climb) else {
            panic!()
        };
        assert_eq!(
            (o.tick, o.states.len(), o.active),
            (11, 3, &[true, true, true][..])
        );
        assert_eq!(o.states[2].pose.header.stamp.nanos(), 11_000_000);
        step(&mut e, 289);
        let z = e.output().states[2].pose.pose.position.z;
        assert!(z > 0.1, "{z}");
        assert_eq!(e.output().tf.unwrap().transforms.len(), 3);
        assert!(e.delete(0));
        assert!(!e.delete(0) && !e.delete(7));
        let frozen = e.output().states[0].clone();
        step(&mut e, 100);
        let o = e.output();
        assert_eq!(o.active, &[false, true, true]);
        assert_eq!(o.states[0], frozen, "a deleted vehicle is not stepped");
        let children: Vec<&str> =
            o.tf.unwrap()
                .transforms
                .iter()
                .map(|t| t.child_frame_id.as_str())
                .collect();
        assert_eq!(children, ["quad1/base_link", "late/base_link"]);
        let d = e.report(&crate::engine::Health::default()).clone();
        let names: Vec<&str> = d.status.iter().map(|s| s.hardware_id.as_str()).collect();
        assert_eq!(names, ["quadsim", "quad1", "late"]);
        let text = format_fleet_changes(e.fleet_changes());
        assert_eq!(parse_fleet_changes(&text).unwrap(), e.fleet_changes());
        assert!(
            text.starts_with("10:spawn:2:late:5.0 5.0 0.0 1.0 "),
            "{text}"
        );
        assert!(text.ends_with(";300:delete:0"), "{text}");
        assert_eq!(parse_fleet_changes("3:warp:1").unwrap_err(), "3:warp:1");
    }
}
