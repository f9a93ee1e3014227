//! rtflight-plant: the simulator — rigid body, motors and sensors — stepping in lockstep with
//! the stack or on real-time deadlines (the loop is `rtflight_runtime::plant_loop`).

use rtflight_laws::schedule::Role;
use std::process::ExitCode;

fn main() -> ExitCode {
    rtflight_runtime::main_with(Role::Plant, rtflight_runtime::plant_loop::run_plant)
}
