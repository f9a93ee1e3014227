//! `rtflight sim`: the in-process reference run.

use clap::{Args, ValueEnum};
use rtflight_config::{Config, MissionFile};
use rtflight_launcher::FlightSummary;
use rtflight_laws::control::control_math::AttitudeSetpointConversion;
use rtflight_laws::sim::{FlightRecorder, ReferenceSim, mission_final_target};
use rtflight_runtime::trajectory::TrajectoryWriter;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Instant;

/// Options of `rtflight sim`.
#[derive(Args, Debug, Clone)]
pub struct SimArgs {
    /// Configuration file (default: the embedded x500 configuration).
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Mission file (default: the embedded survey mission).
    #[arg(long)]
    pub mission: Option<PathBuf>,
    /// Thrust-vector → attitude conversion (overrides `[position] attitude_setpoint`).
    #[arg(long, value_enum)]
    pub attitude_setpoint: Option<Conversion>,
    /// Stop after this much simulated time [s] even if the mission is not complete.
    #[arg(long, default_value_t = 600.0)]
    pub duration: f64,
    /// Print one JSON object instead of text.
    #[arg(long)]
    pub json: bool,
    /// Write the ground truth of every physics step to this CSV file.
    #[arg(long)]
    pub trajectory: Option<PathBuf>,
    /// Write a flight log (ULog, PX4's topic names) of every topic to this file.
    #[arg(long)]
    pub log: Option<PathBuf>,
}

/// `--attitude-setpoint` values.
#[derive(ValueEnum, Debug, Clone, Copy, PartialEq, Eq)]
pub enum Conversion {
    /// PX4's bodyzToAttitude.
    Geometric,
    /// The seed paper's small-angle Eq. 14.
    Linearized,
}

/// Loads the configuration and mission the way every command does.
pub fn load(
    config: Option<&Path>,
    mission: Option<&Path>,
) -> Result<(Config, MissionFile), String> {
    rtflight_runtime::load(config, mission).map_err(|e| e.to_string())
}

/// Runs the reference simulation.
pub fn run(args: &SimArgs) -> Result<ExitCode, String> {
    let (config, mission) = load(args.config.as_deref(), args.mission.as_deref())?;
    let mut params = config
        .stack_params(&mission.mission)
        .map_err(|e| e.to_string())?;
    if let Some(c) = args.attitude_setpoint {
        params.position.control.attitude_setpoint_conversion = match c {
            Conversion::Geometric => AttitudeSetpointConversion::Geometric,
            Conversion::Linearized => AttitudeSetpointConversion::Linearized,
        };
    }
    let mut sim =
        ReferenceSim::new(&params).map_err(|e| format!("{}: [mixer] {e}", config.file))?;
    let step_ns = params.schedule.step_period_ns();
    let mut csv = match &args.trajectory {
        Some(path) => Some(TrajectoryWriter::create_with_period(path, true, step_ns)?),
        None => None,
    };
    let mut log = match &args.log {
        Some(path) => Some(crate::log_cmd::SimLog::create(path, &config)?),
        None => None,
    };
    let max_steps = (args.duration * 1e9 / step_ns as f64).ceil() as u64;
    let mut recorder = FlightRecorder::default();
    let start = Instant::now();
    while sim.next_step() < max_steps {
        let step = sim.next_step();
        let truth = sim.step();
        recorder.observe(&truth);
        if let Some(w) = csv.as_mut() {
            w.push(step, &truth);
        }
        if let Some(l) = log.as_mut() {
            l.step(step, sim.store())?;
        }
        if sim.status().is_some_and(|s| s.mission_completed) {
            break;
        }
    }
    let wall = start.elapsed().as_secs_f64();
    if let Some(w) = csv {
        w.finish()?;
    }
    if let Some(l) = log {
        let path = l.finish()?;
        if !args.json {
            println!("log: {}", path.display());
        }
    }
    let status = sim.status().unwrap_or_default();
    let target = mission_final_target(
        &mission.mission,
        config.plant.home_lat,
        config.plant.home_lon,
    );
    let summary = FlightSummary {
        mission: mission.name.clone(),
        waypoints_total: u32::from(status.mission.count),
        waypoints_reached: u32::from(status.mission.reached),
        completed: status.mission_completed,
        landed: recorder.last.is_some_and(|t| t.on_ground) && !status.armed,
        final_position_error_m: recorder.final_error(&target),
        max_tilt_deg: recorder.max_tilt.to_degrees(),
        sim_time_s: recorder.steps as f64 * step_ns as f64 * 1e-9,
        wall_time_s: wall,
    };
    if args.json {
        println!("{}", serde_json::Value::Object(summary.json_map()));
    } else {
        println!(
            "{} ({:.1} s simulated in {:.2} s, {:.0}× real time)",
            summary.text(),
            summary.sim_time_s,
            summary.wall_time_s,
            summary.real_time_factor()
        );
    }
    Ok(if summary.completed {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(1)
    })
}
