//! Vehicles that come and go at run time (ROS 2 Simulation Interfaces' `SpawnEntity` and
//! `DeleteEntity`, the input events [`super::Input::Spawn`] and [`super::Input::Delete`]): a
//! spawned vehicle takes the next slot and starts at the tick boundary where it is due (its
//! first messages are that tick's); a deleted one keeps its slot, inactive (never stepped,
//! published or recorded again), so that every index — commands, resets, teleports,
//! recordings — keeps meaning the same vehicle.

use super::{vehicle, Engine, VehicleSpec};
use crate::dynamics::RigidBody;
use crate::time::SimTime;

impl Engine {
    /// A new vehicle for slot `v`, named `name`, at `initial`: the config's airframe, the
    /// slot's seed, body frame `<name>/base_link`; its watchdog and motors start as every
    /// vehicle's do (`command.initial`), at the current tick.
    pub(super) fn new_vehicle(
        &self,
        v: usize,
        name: &str,
        initial: RigidBody,
    ) -> (VehicleSpec, vehicle::Vehicle, crate::sim::Outputs) {
        let spec = VehicleSpec::spawned(&self.spec.config, v, name, initial);
        let mut veh = vehicle::Vehicle::of(&spec, &self.spec.config, self.spec.watchdog.clone());
        let t = SimTime::from_tick(self.tick, self.period_ns);
        let out = veh.start(t, true, self.dt);
        (spec, veh, out)
    }

    /// Starts vehicle `name` at `initial` in the next slot now; returns its index.
    pub(super) fn spawn(&mut self, name: &str, initial: RigidBody) -> usize {
        let v = self.vehicles.len();
        let (spec, veh, out) = self.new_vehicle(v, name, initial);
        let spec = &spec;
        let mut m = vehicle::messages(spec, &self.spec.config, self.dt);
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
        v
    }

    /// Removes vehicle `v` now: it is no longer stepped, published or recorded; false if there
    /// is no such vehicle, or it was deleted before.
    pub(super) fn delete(&mut self, v: usize) -> bool {
        if !self.is_active(v) {
            return false;
        }
        self.active[v] = false;
        self.report.remove_vehicle(v);
        self.rebuild_tf();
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::Config;
    use crate::engine::{EngineSpec, Input, Inputs, Tick, VehicleCommand};

    fn fleet(n: usize) -> Engine {
        let mut c = Config::default();
        c.fleet.count = Some(n);
        c.initial_state.position = [0.0, 0.0, 3.0];
        Engine::new(
            EngineSpec::node(&c, 0, "/quadsim"),
            &VehicleSpec::fleet(&c),
            &Inputs::default(),
        )
    }

    fn step(e: &mut Engine, n: usize) {
        for _ in 0..n {
            assert!(matches!(e.tick(&Inputs::default()), Tick::Stepped(_)));
        }
    }

    fn climb(vehicle: usize) -> Input {
        Input::Command(VehicleCommand {
            vehicle,
            msg: crate::msg::Command {
                mode: 0,
                u: [15.0, 0.0, 0.0, 0.0],
                ..Default::default()
            },
        })
    }

    #[test]
    fn a_spawned_vehicle_flies_from_the_tick_it_is_due_and_a_deleted_one_stops() {
        let mut e = fleet(2);
        step(&mut e, 10);
        let initial = RigidBody::at_rest(nalgebra::Vector3::new(5.0, 5.0, 0.0));
        // A spawn and a command to the new vehicle at one boundary: the command reaches it.
        let mut inputs = Inputs::default();
        inputs.push(Input::Spawn {
            name: "late".into(),
            initial,
        });
        inputs.push(climb(2));
        let Tick::Stepped(o) = e.tick(&inputs) else {
            panic!()
        };
        assert_eq!(
            (o.tick, o.states.len(), o.active),
            (11, 3, &[true, true, true][..])
        );
        assert_eq!(o.states[2].pose.header.stamp.nanos(), 11_000_000);
        assert_eq!(e.counters().accepted, 1);
        step(&mut e, 289);
        let z = e.output().states[2].pose.pose.position.z;
        assert!(z > 0.1, "{z}");
        // A deletion then a command to the deleted vehicle: rejected, counted.
        let mut inputs = Inputs::default();
        inputs.push(Input::Delete(0));
        inputs.push(climb(0));
        let frozen = e.output().states[0].clone();
        let Tick::Stepped(o) = e.tick(&inputs) else {
            panic!()
        };
        assert!(o
            .events
            .contains(&crate::engine::Event::Deleted { vehicle: 0 }));
        assert!(o.events.iter().any(|ev| matches!(
            ev,
            crate::engine::Event::Rejected {
                vehicle: 0,
                why: crate::command::Rejection::NoVehicle
            }
        )));
        assert_eq!((e.counters().accepted, e.counters().rejected), (1, 1));
        // Deleting it again, or a vehicle that never was, does nothing.
        let mut again = Inputs::default();
        again.push(Input::Delete(0));
        again.push(Input::Delete(7));
        e.tick(&again);
        step(&mut e, 98);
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
    }
}
