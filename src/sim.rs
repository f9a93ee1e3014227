//! `rtflight sim`: the in-process reference run.

use clap::Args;
use rtflight_config::{Config, MissionFile};
use rtflight_launcher::FlightSummary;
use rtflight_laws::estimation::accuracy::EstimationAccuracy;
use rtflight_laws::sim::{FlightRecorder, ReferenceSim, mission_final_target};
use rtflight_laws::stages::GroundTruth;
use rtflight_runtime::StackArgs;
use rtflight_runtime::trajectory::TrajectoryWriter;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Instant;

/// Options of `rtflight sim`.
#[derive(Args, Debug, Clone)]
pub struct SimArgs {
    /// What to fly (as `rtflight fly` takes it; there is no real-time mode in-process).
    #[command(flatten)]
    pub stack: StackArgs,
    /// Stop after this much simulated time [s] even if the mission is not complete.
    #[arg(long, default_value_t = 600.0)]
    pub duration: f64,
    /// Print one JSON object instead of text.
    #[arg(long)]
    pub json: bool,
    /// Write a flight log (ULog, PX4's topic names) of every topic to this file.
    #[arg(long)]
    pub log: Option<PathBuf>,
}

/// Loads the configuration and mission the way every command does (no override).
pub fn load(
    config: Option<&Path>,
    mission: Option<&Path>,
) -> Result<(Config, MissionFile), String> {
    rtflight_config::Flight::load(config, mission, &rtflight_config::Overrides::default())
        .map(|f| (f.config, f.mission))
        .map_err(|e| e.to_string())
}

/// The vehicle a tool talks to: `vehicle` if given, else the configuration's
/// (`config`, or the embedded one).
pub fn vehicle_name(vehicle: Option<&str>, config: Option<&Path>) -> Result<String, String> {
    match vehicle {
        Some(v) => Ok(v.to_owned()),
        None => Ok(load(config, None)?.0.vehicle.name),
    }
}

/// Judges the estimates `sim` published at `step` against that step's `truth` (origin
/// `home`): each estimate once, at the step it was published; the filter's report with its
/// local position; its bias estimates against the plant's sensors.
pub fn observe_estimation(
    accuracy: &mut EstimationAccuracy,
    sim: &mut ReferenceSim,
    step: u64,
    truth: &GroundTruth,
    home: (f64, f64, f64),
) {
    let store = sim.store();
    let local = store.local_position.filter(|l| l.step == step);
    if let Some(l) = local {
        accuracy.observe_position(truth, &l.value, home);
    }
    if let Some(a) = store.attitude.filter(|a| a.step == step) {
        accuracy.observe_attitude(truth, &a.value);
    }
    if let (Some(e), Some(l)) = (store.estimator_status.filter(|e| e.step == step), local) {
        accuracy.observe_status(truth, &l.value, &e.value, home);
        let (gyro, accel) = sim.stages_mut().plant.sensors().biases();
        accuracy.observe_biases(&e.value, &gyro, &accel);
    }
}

/// Runs the reference simulation.
pub fn run(args: &SimArgs) -> Result<ExitCode, String> {
    let mut stack = args.stack.clone();
    stack.settle_deprecated("rtflight sim");
    if stack.realtime {
        return Err(
            "--realtime: `rtflight sim` is the in-process reference, it has no real-time mode (fly the stack with `rtflight fly --realtime`)"
                .to_owned(),
        );
    }
    let flight = stack.load().map_err(|e| e.to_string())?;
    let (config, mission) = (&flight.config, &flight.mission);
    let params = flight.stack_params().map_err(|e| e.to_string())?;
    let mut sim =
        ReferenceSim::new(&params).map_err(|e| format!("{}: [mixer] {e}", config.file))?;
    let step_ns = params.schedule.step_period_ns();
    let mut csv = match stack.truth_csv() {
        Some(path) => Some(
            TrajectoryWriter::create_with_period(path, true, step_ns).map_err(|e| e.to_string())?,
        ),
        None => None,
    };
    let mut log = match &args.log {
        Some(path) => Some(crate::log_cmd::SimLog::create(path, config)?),
        None => None,
    };
    let max_steps = (args.duration * 1e9 / step_ns as f64).ceil() as u64;
    let mut recorder = FlightRecorder::default();
    let mut accuracy = EstimationAccuracy::default();
    let home = (
        config.plant.home_lat,
        config.plant.home_lon,
        config.plant.home_alt,
    );
    let start = Instant::now();
    while sim.next_step() < max_steps {
        let step = sim.next_step();
        let truth = sim.step();
        recorder.observe(&truth);
        observe_estimation(&mut accuracy, &mut sim, step, &truth, home);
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
        w.finish().map_err(|e| e.to_string())?;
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
        waypoints_reached: u32::from(status.mission.items_done()),
        completed: status.mission_completed,
        landed: recorder.last.is_some_and(|t| t.on_ground) && !status.armed,
        final_position_error_m: recorder.final_error(&target),
        max_tilt_deg: recorder.max_tilt.to_degrees(),
        sim_time_s: recorder.steps as f64 * step_ns as f64 * 1e-9,
        wall_time_s: wall,
    };
    let a = accuracy.report();
    if args.json {
        let mut map = summary.json_map();
        map.insert(
            "estimation".to_owned(),
            rtflight_launcher::summary::estimation_json(config.estimator.filter.name(), &a),
        );
        println!("{}", serde_json::Value::Object(map));
    } else {
        println!(
            "{} ({:.1} s simulated in {:.2} s, {:.0}× real time)",
            summary.text(),
            summary.sim_time_s,
            summary.wall_time_s,
            summary.real_time_factor()
        );
        println!(
            "{}",
            rtflight_launcher::summary::estimation_text(config.estimator.filter.name(), &a)
        );
    }
    Ok(if summary.completed {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(1)
    })
}
