//! The commands the fleet benches feed the engine: every vehicle a command every 10 ticks (a
//! 100 Hz controller each), slightly different per vehicle.

use quadsim::engine::{Input, Inputs, VehicleCommand};
use quadsim::ros::msgs::Command;

/// Clears `inputs` and adds tick `k`'s commands for `n` vehicles.
pub fn fleet_commands(inputs: &mut Inputs, k: usize, n: usize) {
    inputs.clear();
    if k.is_multiple_of(10) {
        for v in 0..n {
            inputs.push(Input::Command(VehicleCommand {
                vehicle: v,
                msg: Command {
                    mode: 0,
                    u: [9.81 + 0.01 * v as f64, 0.1, -0.1, 0.2],
                    ..Command::default()
                },
            }));
        }
    }
}
