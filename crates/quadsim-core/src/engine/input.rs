//! The inputs of a tick: everything that changes the simulated world at a tick boundary, as one
//! ordered list ([`Inputs`]). [`super::Engine::tick`] applies them in their order, then steps;
//! nothing else changes the engine between two ticks. A driver fills the list as requests and
//! commands arrive, a recorder writes it in-stream at its tick, and a re-simulation fills it
//! again from the recording: the same list, the same world.

use crate::config::ParamValue;
use crate::dynamics::RigidBody;
use crate::engine::EntityPatch;
use crate::msg;

/// A command as received for vehicle `vehicle` (an index into the engine's vehicles).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct VehicleCommand {
    pub vehicle: usize,
    pub msg: msg::Command,
}

/// One input event (see the module docs).
#[derive(Clone, Debug, PartialEq)]
pub enum Input {
    /// A command received for a vehicle: validated, then the vehicle's command in force.
    Command(VehicleCommand),
    /// `n` commands that arrived but could not be decoded: rejected and counted.
    Undecodable(u64),
    /// Back to the initial state: one vehicle, or every vehicle (`None`).
    Reset(Option<usize>),
    /// A teleport (Simulation Interfaces `SetEntityState`), checked by
    /// [`EntityPatch::checked`]: the parts it sets, the rest kept.
    SetEntity { vehicle: usize, patch: EntityPatch },
    /// A vehicle put at exactly `body` (how recordings made before the input stream kept a
    /// teleport).
    SetBody { vehicle: usize, body: RigidBody },
    /// A vehicle started in the next slot as `name` at `initial` (Simulation Interfaces
    /// `SpawnEntity`): the config's airframe, the slot's seed (see
    /// [`super::VehicleSpec::spawned`]).
    Spawn { name: String, initial: RigidBody },
    /// A vehicle removed (`DeleteEntity`): never stepped, published or recorded again; its slot
    /// is never reused.
    Delete(usize),
    /// Parameter changes (the runtime keys of [`crate::config::RUNTIME_KEYS`]), all or none.
    Parameters(Vec<(String, ParamValue)>),
}

impl Input {
    /// Whether it can change vehicle `v`'s state (a reset of all, a spawn into slot `v` given
    /// `slots` vehicles before it, or an event naming `v`).
    fn touches(&self, v: usize, slots: usize) -> bool {
        match self {
            Input::Reset(None) => true,
            Input::Reset(Some(x)) | Input::Delete(x) => *x == v,
            Input::SetEntity { vehicle, .. } | Input::SetBody { vehicle, .. } => *vehicle == v,
            Input::Spawn { .. } => slots == v,
            Input::Command(_) | Input::Undecodable(_) | Input::Parameters(_) => false,
        }
    }
}

/// What is due at a tick, in order. Reused from tick to tick by its driver.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Inputs {
    pub events: Vec<Input>,
}

impl Inputs {
    pub fn clear(&mut self) {
        self.events.clear();
    }

    pub fn push(&mut self, input: Input) {
        self.events.push(input);
    }

    /// These commands, in order.
    pub fn commands(commands: impl IntoIterator<Item = VehicleCommand>) -> Self {
        Inputs {
            events: commands.into_iter().map(Input::Command).collect(),
        }
    }

    /// The commands among the events, in order.
    pub fn each_command(&self) -> impl Iterator<Item = &VehicleCommand> {
        self.events.iter().filter_map(|e| match e {
            Input::Command(c) => Some(c),
            _ => None,
        })
    }

    /// Whether any event can change vehicle `v`'s state, given `slots` vehicles now.
    pub(super) fn touch(&self, v: usize, slots: usize) -> bool {
        let mut slots = slots;
        self.events.iter().any(|e| {
            let t = e.touches(v, slots);
            slots += matches!(e, Input::Spawn { .. }) as usize;
            t
        })
    }

    /// The spawns among the events (each takes the next slot).
    pub fn spawns(&self) -> usize {
        self.events
            .iter()
            .filter(|e| matches!(e, Input::Spawn { .. }))
            .count()
    }
}
