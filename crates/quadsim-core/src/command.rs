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

/// Sanity bounds on incoming commands (config key `command.limits`); anything beyond is
/// rejected, not clamped.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CommandLimits {
    /// |collective thrust| in rates and mixer modes [m/s²]. Default 100.
    pub collective: f64,
    /// |body rate| in rates mode [rad/s]. Default 50.
    pub rate: f64,
    /// |u_p|, |u_q| [N·m] and |u_r| [N·m·k²] in mixer mode. Default 1e4.
    pub mixer: f64,
    /// |motor thrust| in motors mode [N]. Default 100.
    pub motor: f64,
}

impl Default for CommandLimits {
    fn default() -> Self {
        CommandLimits {
            collective: 100.0,
            rate: 50.0,
            mixer: 1e4,
            motor: 100.0,
        }
    }
}

/// Why a command was rejected.
#[derive(Clone, Copy, Debug, PartialEq, thiserror::Error)]
pub enum Rejection {
    #[error("unknown mode {0} (expected 0 rates, 1 mixer, 2 motors)")]
    UnknownMode(u8),
    #[error("u[{index}] is not finite ({value})")]
    NonFinite { index: usize, value: f64 },
    #[error("u[{index}] = {value} is beyond the limit ±{limit}")]
    OutOfBounds {
        index: usize,
        value: f64,
        limit: f64,
    },
    /// For a vehicle that does not exist (deleted, or never spawned).
    #[error("no such vehicle (deleted, or never spawned)")]
    NoVehicle,
}

impl Command {
    /// Checks a command as it arrives on the wire.
    pub fn from_wire(mode: u8, u: [f64; 4], limits: &CommandLimits) -> Result<Command, Rejection> {
        let mode = Mode::from_wire(mode).ok_or(Rejection::UnknownMode(mode))?;
        for (index, &value) in u.iter().enumerate() {
            if !value.is_finite() {
                return Err(Rejection::NonFinite { index, value });
            }
            let limit = match (mode, index) {
                (Mode::Rates | Mode::Mixer, 0) => limits.collective,
                (Mode::Rates, _) => limits.rate,
                (Mode::Mixer, _) => limits.mixer,
                (Mode::Motors, _) => limits.motor,
            };
            if value.abs() > limit {
                return Err(Rejection::OutOfBounds {
                    index,
                    value,
                    limit,
                });
            }
        }
        Ok(Command { mode, u })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bad_commands_are_rejected_with_the_reason() {
        let l = CommandLimits::default();
        assert_eq!(
            Command::from_wire(7, [0.0; 4], &l),
            Err(Rejection::UnknownMode(7))
        );
        assert!(matches!(
            Command::from_wire(0, [9.81, f64::NAN, 0.0, 0.0], &l),
            Err(Rejection::NonFinite { index: 1, .. })
        ));
        assert!(matches!(
            Command::from_wire(1, [9.81, 0.0, 0.0, f64::INFINITY], &l),
            Err(Rejection::NonFinite { index: 3, .. })
        ));
        assert!(matches!(
            Command::from_wire(2, [1e30, 0.0, 0.0, 0.0], &l),
            Err(Rejection::OutOfBounds { index: 0, .. })
        ));
        assert_eq!(
            Command::from_wire(0, [9.81, 0.1, -0.2, 0.3], &l),
            Ok(Command::new(Mode::Rates, [9.81, 0.1, -0.2, 0.3]))
        );
    }
}
