//! `rtflight fly`: the multi-process stack.

use clap::Args;
use rtflight_config::RestartPolicy;
use rtflight_launcher::{FlyOptions, Operator, Simulator, fly};
use rtflight_laws::named::Named;
use rtflight_runtime::StackArgs;
use std::path::PathBuf;
use std::process::ExitCode;

/// Options of `rtflight fly`.
#[derive(Args, Debug, Clone)]
pub struct FlyArgs {
    /// What to fly and how (passed on to every process).
    #[command(flatten)]
    pub stack: StackArgs,
    /// Stop after this much simulated time [s].
    #[arg(long)]
    pub duration: Option<f64>,
    /// Print one JSON object (the `rtflight sim` fields plus per-process figures).
    #[arg(long)]
    pub json: bool,
    /// Write the latency report here: summary.json, <process>.hlog interval logs, SVG plots.
    #[arg(long)]
    pub report: Option<PathBuf>,
    /// Restart policy for every role but the plant, overriding `[runtime.<role>] restart`:
    /// `never` stops the whole stack at the first death (and exits non-zero), `on-failure`
    /// restarts a role that crashed or hung.
    #[arg(long, value_parser = parse_restart)]
    pub restart: Option<RestartPolicy>,
    /// The world: `plant` (the built-in plant over iceoryx2), `mavlink` (the built-in plant
    /// serving PX4's simulator MAVLink API at `[simulator.mavlink] serve`, the bridge in the
    /// plant's place; the whole loop closed over that one TCP connection) or `board` (the
    /// built-in plant playing an autopilot board at `[sensors.board] serve`, the board source
    /// reading it; needs `[sensors] source = "board"` and `--realtime`). Default: `[sensors]
    /// source`.
    #[arg(long, value_parser = Simulator::parse_name)]
    pub simulator: Option<Simulator>,
    /// Who flies the vehicle: `launcher` (arm and start the mission now) or `gcs` (start with
    /// no command and wait for a ground station on the `[gcs]` links to upload, arm and
    /// start; the flight ends once the vehicle has landed and disarmed). `gcs` needs
    /// `--realtime`.
    #[arg(long, value_parser = Operator::parse_name, default_value = "launcher")]
    pub operator: Operator,
    /// Write the flight log (ULog) to this file. Default: `<[logger] dir>/<date>_<time>_<mission>.ulg`
    /// when `[logger] log_flights` is on.
    #[arg(long, conflicts_with = "no_log")]
    pub log: Option<PathBuf>,
    /// Write no flight log.
    #[arg(long)]
    pub no_log: bool,
}

/// `never` or `on-failure` (`always` is for a role's own `[runtime.<role>] restart`).
pub fn parse_restart(s: &str) -> Result<RestartPolicy, String> {
    match RestartPolicy::from_name(s) {
        Some(p @ (RestartPolicy::Never | RestartPolicy::OnFailure)) => Ok(p),
        _ => Err(format!(
            "{s:?} is not {:?} or {:?}",
            RestartPolicy::Never.name(),
            RestartPolicy::OnFailure.name()
        )),
    }
}

/// Runs `rtflight fly`.
pub fn run(args: &FlyArgs) -> Result<ExitCode, String> {
    let mut stack = args.stack.clone();
    stack.settle_deprecated("rtflight fly");
    let log = match (&args.log, args.no_log) {
        (Some(path), _) => Some(path.clone()),
        (None, true) => None,
        (None, false) => {
            let rtflight_config::Flight { config, mission } =
                stack.load().map_err(|e| e.to_string())?;
            if config.logger.log_flights {
                let dir = std::path::Path::new(&config.logger.dir);
                let logger = &config.logger;
                let deleted = rtflight_launcher::flight_log::enforce_retention(
                    dir,
                    logger.max_logs,
                    logger.max_total_mb,
                )
                .map_err(|e| format!("[logger] retention in {}: {e}", dir.display()))?;
                for path in deleted {
                    eprintln!(
                        "rtflight fly: deleted the old log {} ([logger] max_logs = {}, max_total_mb = {})",
                        path.display(),
                        logger.max_logs,
                        logger.max_total_mb
                    );
                }
                Some(rtflight_launcher::flight_log::default_path(
                    dir,
                    &mission.name,
                ))
            } else {
                None
            }
        }
    };
    if log.is_some() {
        // The logger's decimation names logged topics: checked before anything starts.
        let config = stack.load().map_err(|e| e.to_string())?.config;
        rtflight_ulog::topics::log_intervals_us(&config).map_err(|e| e.to_string())?;
    }
    let options = FlyOptions {
        stack,
        duration: args.duration,
        quiet: false,
        report: args.report.clone(),
        restart: args.restart,
        chaos: None,
        simulator: args.simulator,
        operator: args.operator,
        allow_gcs: true,
        log,
    };
    let report = fly(&options).map_err(|e| e.to_string())?;
    if args.json {
        println!("{}", report.to_json());
    } else {
        report.print_summary();
    }
    Ok(ExitCode::from(report.exit_code()))
}
