//! `rtflight`: the command line of the stack.
//!
//! - `rtflight fly` — fly a mission with the multi-process stack (one process per stage).
//! - `rtflight sim` — the in-process reference simulation (every stage in one process).
//! - `rtflight chaos` — fault injection: kill, hang or crash processes mid-flight, measure recovery.
//! - `rtflight top` — live view of a running stack.
//! - `rtflight bench stack` — multi-process lockstep vs in-process reference.
//! - `rtflight bench latency` — loop jitter and latency beside cyclictest and raw iceoryx2.
//! - `rtflight bench soak` — the long run: does anything grow over an hour of flights.
//! - `rtflight check-config FILE` — validate a configuration file.
//! - `rtflight params export|import` — the PX4 parameters as QGroundControl `.params` files.

mod bench;
mod bench_mavlink;
mod bench_nodes;
mod bench_soak;
mod bench_standby;
mod calibrate;
mod chaos;
mod compare;
mod compare_estimators;
mod doctor;
mod fly;
mod inject;
mod latency;
mod log_cmd;
mod params_cmd;
mod replay;
mod service;
mod sim;
mod top;

use clap::{Parser, Subcommand};
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(Parser)]
#[command(
    name = "rtflight",
    version,
    about = "Real-time multi-process multicopter flight-control stack"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Fly a mission with the full multi-process stack (default: embedded config, survey mission).
    Fly(fly::FlyArgs),
    /// Fly a mission with every stage in this one process (the bit-exact reference).
    Sim(sim::SimArgs),
    /// Compare the mission setpoint generations (v1.6.5, px4, step) on the paper's scenario and
    /// the survey: tilt, speed, time, cross-track, overshoot; the paper's Fig. 14–16 as SVG.
    Compare(compare::CompareArgs),
    /// Kill, hang or crash control processes mid-flight; measure detection, failsafe and recovery.
    Chaos(chaos::ChaosArgs),
    /// Live view of a running stack: rate, jitter, compute, CPU, deadlines per process.
    Top(top::TopArgs),
    /// Fail a sensor of a running stack now (PX4's failure types), for a time or until `ok`.
    Inject(inject::InjectArgs),
    /// Benchmarks of the whole stack.
    #[command(subcommand)]
    Bench(bench::BenchCommand),
    /// A helper process of `rtflight bench latency` (ring node or UDP echo).
    #[command(name = "__bench-node", hide = true)]
    BenchNode(bench_nodes::NodeArgs),
    /// Export the configuration's PX4 parameters to, or import them from, a QGroundControl
    /// .params file.
    #[command(subcommand)]
    Params(params_cmd::ParamsCommand),
    /// Calibrate the gyro (at rest) or the accelerometer (six sides) against the live sensor
    /// source, writing PX4's CAL_* values into the configuration.
    Calibrate(calibrate::CalibrateArgs),
    /// Read a flight log (ULog) back.
    #[command(subcommand)]
    Log(log_cmd::LogCommand),
    /// A systemd unit for the stack: print it, or install it under /etc/systemd/system.
    #[command(subcommand)]
    Service(service::ServiceCommand),
    /// Check this machine's real-time readiness against a configuration: one line per check
    /// (pass, warn, fail) with what was measured and the fix; exit 1 when a check fails.
    Doctor(doctor::DoctorArgs),
    /// Validate a configuration file: unknown keys, wrong types and out-of-range values;
    /// with --print, print the effective configuration (every key, defaults included).
    CheckConfig {
        /// The configuration file (with --print: default the embedded configuration).
        #[arg(required_unless_present = "print")]
        file: Option<PathBuf>,
        /// Print the effective configuration as TOML: every key of every section.
        #[arg(long)]
        print: bool,
    },
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Fly(args) => fly::run(&args),
        Command::Sim(args) => sim::run(&args),
        Command::Compare(args) => compare::run(&args),
        Command::Chaos(args) => chaos::run(&args),
        Command::Bench(command) => bench::run(&command),
        Command::Top(args) => top::run(&args),
        Command::Inject(args) => inject::run(&args),
        Command::BenchNode(args) => bench_nodes::node_main(&args),
        Command::Params(command) => params_cmd::run(&command),
        Command::Log(command) => log_cmd::run(&command),
        Command::Calibrate(args) => calibrate::run(&args),
        Command::Doctor(args) => doctor::run(&args),
        Command::Service(command) => service::run(&command),
        Command::CheckConfig { file, print } => check_config(file.as_deref(), print),
    };
    match result {
        Ok(code) => code,
        Err(message) => {
            eprintln!("rtflight: {message}");
            ExitCode::from(2)
        }
    }
}

/// `rtflight check-config`: the file is read as every process reads it, the logger's
/// topic names included, and against this machine (every configured core online). Every
/// error is listed, not only the first; `--print` shows what a flight on it runs with.
fn check_config(file: Option<&std::path::Path>, print: bool) -> Result<ExitCode, String> {
    let (name, text) = match file {
        Some(f) => (
            f.display().to_string(),
            std::fs::read_to_string(f).map_err(|e| format!("{}: cannot read: {e}", f.display()))?,
        ),
        None => (
            rtflight_config::DEFAULT_CONFIG_NAME.to_owned(),
            rtflight_config::DEFAULT_CONFIG.to_owned(),
        ),
    };
    let (config, errors) = rtflight_config::Config::read_past_errors(&text, &name);
    let mut errors: Vec<String> = errors.iter().map(ToString::to_string).collect();
    if let Some(config) = &config {
        // The logger's topic names, each one.
        let mut intervals = config.clone();
        while let Err(e) = rtflight_ulog::topics::log_intervals_us(&intervals) {
            let topic = e
                .location
                .trim_start_matches("[logger.interval_ms] ")
                .to_owned();
            errors.push(e.to_string());
            if intervals.log_intervals_ms.remove(&topic).is_none() {
                break;
            }
        }
        let cores = doctor::cores(&doctor::Host::this_machine(), config);
        if cores.status == doctor::Status::Fail {
            errors.push(format!(
                "{name}: {} on this machine: {}",
                cores.measured, cores.fix
            ));
        }
    }
    if !errors.is_empty() {
        for e in &errors {
            eprintln!("rtflight: {e}");
        }
        return Err(format!(
            "{name}: {} error{}",
            errors.len(),
            if errors.len() == 1 { "" } else { "s" }
        ));
    }
    let Some(config) = config else {
        return Err(format!("{name}: cannot be read"));
    };
    for advice in config.advisories() {
        eprintln!("{}: warning: {advice}", config.file);
    }
    if print {
        print!("{}", config.to_toml());
    } else {
        println!(
            "{}: ok (vehicle {:?}, {} rotors)",
            config.file,
            config.vehicle.name,
            config.mixer.rotors.len()
        );
    }
    Ok(ExitCode::SUCCESS)
}
