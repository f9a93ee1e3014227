//! rtflight-commander: arming, flight mode, land detection and mission progress; publishes
//! the vehicle status and the position setpoint triplet at the navigator rate. A restart
//! resumes from the last checkpoint (warm) or from the safety registers (cold): it never
//! disarms a flying vehicle. When the stack is no longer whole (supervisor dead, or a role
//! given up) it lands. A mission uploaded by a ground station (`mission`) replaces the one
//! flown between two steps, atomically; so do the geofence and rally points (`fence`).

use rtflight_laws::schedule::Role;
use rtflight_laws::stages::commander::{CommanderInputs, CommanderStage};
use rtflight_laws::stages::{ArmingCheck, Stage};
use rtflight_msg as msg;
use rtflight_runtime::{Restored, RunOptions};
use std::process::ExitCode;

fn main() -> ExitCode {
    rtflight_runtime::main_with(Role::Commander, |p| {
        let local_position = p.input::<msg::LocalPosition>()?;
        let global_position = p.input::<msg::GlobalPosition>()?;
        let attitude_setpoint = p.input::<msg::AttitudeSetpoint>()?;
        let command = p.input::<msg::OperatorCommand>()?;
        let plan = p.input::<msg::MissionPlan>()?;
        let fence = p.input::<msg::FencePlan>()?;
        // A companion program's setpoints (the ground-station endpoint's); flown in Offboard.
        let offboard = p.input::<msg::OffboardSetpoint>()?;
        let status = p.output::<msg::VehicleStatus>()?;
        let setpoint = p.output::<msg::PositionSetpoint>()?;
        let mut stage = CommanderStage::new(p.params.commander, p.params.mission);
        stage.load_fence(p.params.fence, p.params.rally, 0);
        if let Restored::Cold { .. } = p.restore(&mut stage)?
            && let Some(r) = p.safety_registers()
        {
            stage.resume_cold(r.mode, r.failsafe, r.mission_current, r.mission_reached);
        }
        // The newest fence plan looked at (a refused one is not looked at again).
        let mut fence_seen = 0;
        p.run(RunOptions::default(), |s| {
            if let Some(plan) = plan
                .latest_received()
                .filter(|p| p.value.id > stage.mission_id())
            {
                match plan.value.mission() {
                    _ if plan.value.is_cleared() => stage.clear_mission(plan.value.id),
                    Ok(mission) => stage.load_mission(mission, plan.value.id),
                    // Validated by the endpoint already; never fly a broken one.
                    Err(e) => {
                        eprintln!("rtflight-commander: mission {} refused: {e}", plan.value.id);
                        stage.refuse_mission(plan.value.id);
                    }
                }
            }
            if let Some(f) = fence
                .latest_received()
                .filter(|f| f.value.id > stage.fence_id().max(fence_seen))
            {
                fence_seen = f.value.id;
                match (f.value.fence(), f.value.rally()) {
                    (Ok(fence), Ok(rally)) => stage.load_fence(fence, rally, f.value.id),
                    // Validated by the endpoint already; the fence in use stays.
                    (Err(e), _) => {
                        eprintln!("rtflight-commander: fence {} refused: {e}", f.value.id)
                    }
                    (_, Err(i)) => eprintln!(
                        "rtflight-commander: fence {} refused: rally point {} out of range",
                        f.value.id,
                        i + 1
                    ),
                }
            }
            let Some(local_position) = local_position.fresh_sample() else {
                return;
            };
            let out = stage.step(&CommanderInputs {
                local_position,
                global_position: global_position.fresh_sample(),
                attitude_setpoint: attitude_setpoint.fresh_sample(),
                command: command.latest_received().map(|c| c.value),
                supervision_lost: s.supervision.supervisor_lost || s.supervision.role_given_up,
                // What the other processes judge (the output board, the sensors), carried
                // by the supervisor from their heartbeats.
                arming_check: s
                    .supervision
                    .failing_arming_check
                    .map_or(ArmingCheck::Pass, |(_, check)| check),
                offboard: offboard.sample_any_age(),
            });
            s.publish(&status, &out.status);
            s.publish(&setpoint, &out.setpoint);
            s.failsafe(msg::FailsafeKind::FailsafeMode, out.status.failsafe);
            s.checkpoint(&mut stage);
        })
    })
}
