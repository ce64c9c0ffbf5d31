//! The four-channel command of `quadsim_msgs/msg/Command`, as the core sees it.

use serde::{Deserialize, Serialize};

/// How the four numbers of a command are read (the `mode` field of the message).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Mode {
    /// `[collective thrust m/s², roll rate, pitch rate, yaw rate rad/s (body)]` through the rate
    /// controller.
    Rates = 0,
    /// `[u_c, u_p, u_q, u_r]`: the seed's mixer inputs, straight in.
    Mixer = 1,
    /// `[F1, F2, F3, F4]`: motor thrusts [N].
    Motors = 2,
}

impl Mode {
    pub fn from_wire(mode: u8) -> Option<Mode> {
        match mode {
            0 => Some(Mode::Rates),
            1 => Some(Mode::Mixer),
            2 => Some(Mode::Motors),
            _ => None,
        }
    }

    pub fn wire(self) -> u8 {
        self as u8
    }

    pub fn name(self) -> &'static str {
        match self {
            Mode::Rates => "rates",
            Mode::Mixer => "mixer",
            Mode::Motors => "motors",
        }
    }
}

/// One command, held until the next (zero-order hold).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Command {
    pub mode: Mode,
    pub u: [f64; 4],
}

impl Command {
    /// All motors off: zero thrust in motor mode.
    pub const IDLE: Command = Command {
        mode: Mode::Motors,
        u: [0.0; 4],
    };

    pub fn new(mode: Mode, u: [f64; 4]) -> Self {
        Command { mode, u }
    }
}
