//! `rtflight sim`: the in-process reference run.

use clap::{Args, ValueEnum};
use rtflight_config::{Config, MissionFile};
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
    let config = match config {
        Some(p) => Config::load(p),
        None => Config::embedded_default(),
    }
    .map_err(|e| e.to_string())?;
    let mission = match mission {
        Some(p) => rtflight_config::load_mission(p),
        None => rtflight_config::default_mission(),
    }
    .map_err(|e| e.to_string())?;
    Ok((config, mission))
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
        if sim.status().is_some_and(|s| s.mission_completed) {
            break;
        }
    }
    let wall = start.elapsed().as_secs_f64();
    if let Some(w) = csv {
        w.finish()?;
    }
    let status = sim.status().unwrap_or_default();
    let target = mission_final_target(
        &mission.mission,
        config.plant.home_lat,
        config.plant.home_lon,
    );
    let summary = Summary {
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
    summary.print(args.json);
    Ok(if summary.completed {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(1)
    })
}

/// What a run reports.
#[derive(Debug, Clone)]
pub struct Summary {
    /// Mission name.
    pub mission: String,
    /// Mission items.
    pub waypoints_total: u32,
    /// Items completed.
    pub waypoints_reached: u32,
    /// Mission complete (landed and disarmed if it ends with a landing).
    pub completed: bool,
    /// On the ground and disarmed at the end.
    pub landed: bool,
    /// Distance from the final position to the mission's final target [m].
    pub final_position_error_m: f64,
    /// Largest tilt [deg].
    pub max_tilt_deg: f64,
    /// Simulated time [s].
    pub sim_time_s: f64,
    /// Wall time [s].
    pub wall_time_s: f64,
}

impl Summary {
    /// The JSON object (the fields both `sim` and `fly` print).
    pub fn to_json(&self) -> serde_json::Map<String, serde_json::Value> {
        let mut m = serde_json::Map::new();
        m.insert("mission".into(), self.mission.clone().into());
        m.insert("waypoints_total".into(), self.waypoints_total.into());
        m.insert("waypoints_reached".into(), self.waypoints_reached.into());
        m.insert("completed".into(), self.completed.into());
        m.insert("landed".into(), self.landed.into());
        m.insert(
            "final_position_error_m".into(),
            self.final_position_error_m.into(),
        );
        m.insert("max_tilt_deg".into(), self.max_tilt_deg.into());
        m.insert("sim_time_s".into(), self.sim_time_s.into());
        m.insert("wall_time_s".into(), self.wall_time_s.into());
        m.insert(
            "real_time_factor".into(),
            (self.sim_time_s / self.wall_time_s.max(1e-9)).into(),
        );
        m
    }

    fn print(&self, json: bool) {
        if json {
            println!("{}", serde_json::Value::Object(self.to_json()));
        } else {
            println!(
                "mission {}: {} of {} items reached, {}; final position error {:.3} m, max tilt {:.1}°, {:.1} s simulated in {:.2} s ({:.0}× real time)",
                self.mission,
                self.waypoints_reached,
                self.waypoints_total,
                if self.completed {
                    "completed"
                } else {
                    "NOT completed"
                },
                self.final_position_error_m,
                self.max_tilt_deg,
                self.sim_time_s,
                self.wall_time_s,
                self.sim_time_s / self.wall_time_s.max(1e-9)
            );
        }
    }
}
