//! `rtflight fly`: the multi-process stack.

use clap::Args;
use rtflight_launcher::{FlyOptions, fly};
use std::path::PathBuf;
use std::process::ExitCode;

/// Options of `rtflight fly`.
#[derive(Args, Debug, Clone)]
pub struct FlyArgs {
    /// Configuration file (default: the embedded x500 configuration).
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Mission file (default: the embedded survey mission).
    #[arg(long)]
    pub mission: Option<PathBuf>,
    /// Real-time mode: the plant steps on absolute 800 Hz deadlines (default: lockstep).
    #[arg(long)]
    pub realtime: bool,
    /// Stop after this much simulated time [s].
    #[arg(long)]
    pub duration: Option<f64>,
    /// Print one JSON object (the `rtflight sim` fields plus per-process figures).
    #[arg(long)]
    pub json: bool,
    /// Write the ground truth of every physics step to this CSV file.
    #[arg(long)]
    pub trajectory: Option<PathBuf>,
    /// Thrust-vector → attitude conversion: geometric (PX4) or linearized (paper Eq. 14).
    #[arg(long)]
    pub attitude_setpoint: Option<String>,
    /// Write the latency report here: summary.json, <process>.hlog interval logs, SVG plots.
    #[arg(long)]
    pub report: Option<PathBuf>,
}

/// Runs `rtflight fly`.
pub fn run(args: &FlyArgs) -> Result<ExitCode, String> {
    let options = FlyOptions {
        config: args.config.clone(),
        mission: args.mission.clone(),
        realtime: args.realtime,
        duration: args.duration,
        trajectory: args.trajectory.clone(),
        attitude_setpoint: args.attitude_setpoint.clone(),
        quiet: false,
        report: args.report.clone(),
    };
    let report = fly(&options).map_err(|e| e.to_string())?;
    if args.json {
        println!("{}", report.to_json());
    } else {
        report.print_summary();
    }
    Ok(ExitCode::from(report.exit_code()))
}
