//! `rtflight bench soak`: the long run — a real-time flight that repeats its mission until
//! its duration, sampling every process (memory, descriptors, CPU, shared memory, overruns,
//! end-to-end latency per minute), with kills if asked (`rtflight_launcher::soak`).

use clap::Args;
use rtflight_launcher::FlyOptions;
use rtflight_launcher::soak::{SoakOptions, soak};
use rtflight_runtime::StackArgs;
use std::path::PathBuf;
use std::process::ExitCode;

/// Options of `rtflight bench soak`.
#[derive(Args, Debug, Clone)]
pub struct BenchSoakArgs {
    /// Configuration file (default: embedded).
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Mission file, flown again after each landing (default: the embedded survey mission).
    #[arg(long)]
    pub mission: Option<PathBuf>,
    /// How long to fly [s].
    #[arg(long)]
    pub duration: f64,
    /// Control roles to kill a minute (SIGKILL, in causal order round robin); 1 is 60 kills
    /// an hour.
    #[arg(long, default_value_t = 0.0)]
    pub kills_per_minute: f64,
    /// Time between two samples of every process [s].
    #[arg(long, default_value_t = 5.0)]
    pub sample_every: f64,
    /// Print one JSON object (figures, and every process's series).
    #[arg(long)]
    pub json: bool,
    /// Write soak.json, the series as CSV (processes, stack, minutes) and one SVG per figure
    /// here.
    #[arg(long)]
    pub report: Option<PathBuf>,
    /// Keep the flight log (ULog) in this file (default: a temporary one, removed at the end;
    /// its size is measured either way).
    #[arg(long)]
    pub log: Option<PathBuf>,
}

/// Runs `rtflight bench soak`.
pub fn run(args: &BenchSoakArgs) -> Result<ExitCode, String> {
    let own_log = args.log.is_none();
    let log = args.log.clone().unwrap_or_else(|| {
        std::env::temp_dir().join(format!("rtflight-soak-{}.ulg", std::process::id()))
    });
    let options = SoakOptions {
        fly: FlyOptions {
            stack: StackArgs {
                config: args.config.clone(),
                mission: args.mission.clone(),
                ..StackArgs::default()
            },
            log: Some(log.clone()),
            ..FlyOptions::default()
        },
        duration_s: args.duration,
        kills_per_minute: args.kills_per_minute,
        sample_every_s: args.sample_every,
        report: args.report.clone(),
    };
    let report = soak(&options);
    if own_log {
        let _ = std::fs::remove_file(&log);
    }
    let report = report.map_err(|e| e.to_string())?;
    if args.json {
        println!("{}", report.to_json());
    } else {
        report.print();
    }
    Ok(ExitCode::from(report.exit_code()))
}
