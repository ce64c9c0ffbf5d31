//! The command watchdog: no valid command for `timeout` → the configured failsafe action, until
//! the next valid command. Pure: time is sim time, handed in.

use serde::{Deserialize, Serialize};

use crate::command::{Command, Mode};
use crate::time::SimTime;

/// What the vehicle does when commands stop (config key `command.failsafe`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum FailsafeAction {
    /// Zero body rates at hover thrust (u_c = g) through the rate controller.
    Hover,
    /// Motors off.
    Cut,
    /// Keep the last valid command.
    Hold,
}

/// What the vehicle does before its first command (config key `command.initial`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum InitialCommand {
    /// Motors idle (off): a vehicle on the ground stays there.
    Idle,
    /// Zero rates at hover thrust.
    Hover,
}

/// A change of the watchdog's state, for /diagnostics and the log.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FailsafeEvent {
    Engaged,
    Cleared,
}

#[derive(Clone, Debug, PartialEq)]
pub struct Watchdog {
    timeout_ns: u64,
    action: FailsafeAction,
    hover: Command,
    initial: Command,
    last: Option<(SimTime, Command)>,
    engaged: bool,
}

impl Watchdog {
    /// `gravity` sets the hover thrust [m/s²].
    pub fn new(
        timeout: SimTime,
        action: FailsafeAction,
        initial: InitialCommand,
        gravity: f64,
    ) -> Self {
        let hover = Command::new(Mode::Rates, [gravity, 0.0, 0.0, 0.0]);
        Watchdog {
            timeout_ns: timeout.nanos(),
            action,
            hover,
            initial: match initial {
                InitialCommand::Idle => Command::IDLE,
                InitialCommand::Hover => hover,
            },
            last: None,
            engaged: false,
        }
    }

    pub fn engaged(&self) -> bool {
        self.engaged
    }

    /// A new timeout and action (a parameter change): the command in force and the failsafe's
    /// state carry over, judged by the new values from the next [`Watchdog::active`].
    pub fn retune(&mut self, timeout: SimTime, action: FailsafeAction) {
        self.timeout_ns = timeout.nanos();
        self.action = action;
    }

    /// The command in force before the first one arrives.
    pub fn initial(&self) -> Command {
        self.initial
    }

    /// A valid command arrived at `t`.
    pub fn command(&mut self, t: SimTime, cmd: Command) -> Option<FailsafeEvent> {
        self.last = Some((t, cmd));
        std::mem::take(&mut self.engaged).then_some(FailsafeEvent::Cleared)
    }

    /// The command in force at `t`, and the event if the failsafe engages now.
    pub fn active(&mut self, t: SimTime) -> (Command, Option<FailsafeEvent>) {
        let Some((since, cmd)) = self.last else {
            return (self.initial, None);
        };
        if t.nanos().saturating_sub(since.nanos()) < self.timeout_ns {
            return (cmd, None);
        }
        let event = (!self.engaged).then_some(FailsafeEvent::Engaged);
        self.engaged = true;
        let fallback = match self.action {
            FailsafeAction::Hover => self.hover,
            FailsafeAction::Cut => Command::IDLE,
            FailsafeAction::Hold => cmd,
        };
        (fallback, event)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ms(x: u64) -> SimTime {
        SimTime::from_nanos(x * 1_000_000)
    }

    #[test]
    fn engages_after_the_timeout_and_clears_on_the_next_command() {
        let mut w = Watchdog::new(ms(500), FailsafeAction::Hover, InitialCommand::Idle, 9.81);
        assert_eq!(w.active(ms(0)), (Command::IDLE, None));
        let c = Command::new(Mode::Mixer, [9.0, 0.0, 0.0, 1.0]);
        assert_eq!(w.command(ms(10), c), None);
        assert_eq!(w.active(ms(509)), (c, None));
        let hover = Command::new(Mode::Rates, [9.81, 0.0, 0.0, 0.0]);
        assert_eq!(w.active(ms(510)), (hover, Some(FailsafeEvent::Engaged)));
        assert_eq!(w.active(ms(600)), (hover, None));
        assert!(w.engaged());
        assert_eq!(w.command(ms(700), c), Some(FailsafeEvent::Cleared));
        assert_eq!(w.active(ms(701)), (c, None));
    }

    #[test]
    fn cut_and_hold_actions() {
        let c = Command::new(Mode::Motors, [1.0; 4]);
        let mut cut = Watchdog::new(ms(100), FailsafeAction::Cut, InitialCommand::Hover, 9.81);
        assert_eq!(cut.active(ms(0)).0.mode, Mode::Rates);
        cut.command(ms(0), c);
        assert_eq!(cut.active(ms(100)).0, Command::IDLE);
        let mut hold = Watchdog::new(ms(100), FailsafeAction::Hold, InitialCommand::Idle, 9.81);
        hold.command(ms(0), c);
        assert_eq!(hold.active(ms(1000)), (c, Some(FailsafeEvent::Engaged)));
    }
}
