//! rtflight-plant: the simulator — rigid body, motors and sensors — stepping in lockstep with
//! the stack or on real-time deadlines (its pacer is `rtflight_runtime::source`). With
//! `--serve-mavlink ADDRESS` it is a stand-alone simulator instead, serving PX4's simulator
//! MAVLink API to the simulator bridge (or to PX4 SITL): see `serve.rs`; with
//! `--serve-board ADDRESS` it plays an autopilot board's sensor stream: see `serve_board.rs`.

mod serve;
mod serve_board;

use rtflight_laws::model::sensor_faults::{Failure, FaultySensor};
use rtflight_laws::schedule::Role;
use rtflight_laws::stages::plant::PlantStage;
use rtflight_laws::stages::{ActuatorOutputs, ArmingCheck};
use rtflight_runtime::SourceError;
use rtflight_runtime::source::{Source, SourceStep, run_source};
use std::process::ExitCode;

/// The built-in plant as the stack's source.
struct Plant(PlantStage);

impl Source for Plant {
    fn external_clock(&self) -> bool {
        false
    }

    fn sample(
        &mut self,
        k: u64,
        _: &mut dyn FnMut(ArmingCheck) -> bool,
    ) -> Result<Option<SourceStep>, SourceError> {
        let out = self.0.sample(k);
        Ok(Some(SourceStep {
            sensors: out.sensors,
            truth: Some(out.truth),
            skipped_steps: 0,
            // Simulated: sampled the moment it is read.
            sampled_wall_ns: None,
            faults: out.faults,
        }))
    }

    fn inject(
        &mut self,
        k: u64,
        sensor: FaultySensor,
        instance: u8,
        failure: Failure,
        duration_steps: u64,
    ) -> bool {
        self.0.inject(sensor, instance, failure, k, duration_steps);
        true
    }

    fn advance(
        &mut self,
        _: u64,
        actuator: Option<&ActuatorOutputs>,
        age: u64,
    ) -> Result<(), SourceError> {
        self.0.advance(actuator, age);
        Ok(())
    }
}

fn main() -> ExitCode {
    if let Some(code) = serve::main_if_serving() {
        return code;
    }
    if let Some(code) = serve_board::main_if_serving() {
        return code;
    }
    rtflight_runtime::main_with(Role::Plant, |p| {
        let mut plant = Plant(PlantStage::new(p.schedule, p.params.plant));
        run_source(p, &mut plant)
    })
}
