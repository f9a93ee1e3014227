//! `rtflight chaos`: kill, hang or crash control processes mid-flight, fail sensors, and
//! measure how the stack notices, fails safe and recovers (the fault plan and its measurement are
//! `rtflight_launcher::chaos`).

use clap::Args;
use rtflight_launcher::FlyOptions;
use rtflight_launcher::chaos::{ChaosOptions, chaos};
use rtflight_launcher::sensor_chaos::SensorChaos;
use rtflight_laws::model::sensor_faults::{Failure, FaultySensor};
use rtflight_laws::schedule::Role;
use rtflight_msg::{FaultSignal, Named};
use rtflight_runtime::StackArgs;
use std::path::PathBuf;
use std::process::ExitCode;

/// Options of `rtflight chaos`.
#[derive(Args, Debug, Clone)]
pub struct ChaosArgs {
    /// What to fly and how (as `rtflight fly`). Lockstep: faults at exact simulation steps;
    /// `--realtime`: at random wall times of a real-time flight.
    #[command(flatten)]
    pub stack: StackArgs,
    /// Faults to inject.
    #[arg(long, default_value_t = 6)]
    pub kills: usize,
    /// Seed of the fault plan (times and roles).
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Roles to fault, comma-separated (default: every control role).
    #[arg(long, value_delimiter = ',', value_parser = parse_role)]
    pub roles: Option<Vec<Role>>,
    /// How: kill (SIGKILL), stop (SIGSTOP: a hang), segv (SIGSEGV), or corrupt (a silent
    /// fault: one bit of the state flipped; lockstep, roles with an active standby).
    #[arg(long, default_value = "kill", value_parser = FaultSignal::parse_name)]
    pub signal: FaultSignal,
    /// Lockstep: simulated time a faulted role stays down before it is respawned [ms].
    #[arg(long, default_value_t = 20.0)]
    pub downtime_ms: f64,
    /// Sensor faults to inject beside the kills: the plant fails a sensor (PX4's failure
    /// types) for --sensor-fault-duration, and each is measured.
    #[arg(long, default_value_t = 0)]
    pub sensor_faults: usize,
    /// Sensors to fail, comma-separated (default: gyro,accel,mag,baro,gps).
    #[arg(long, value_delimiter = ',', value_parser = FaultySensor::parse_name)]
    pub sensors: Option<Vec<FaultySensor>>,
    /// Failure types to use, comma-separated (default: off,stuck,garbage,wrong,slow,delayed,intermittent).
    #[arg(long, value_delimiter = ',', value_parser = Failure::parse_name)]
    pub failures: Option<Vec<Failure>>,
    /// How long each sensor fault lasts [s].
    #[arg(long, default_value_t = 5.0)]
    pub sensor_fault_duration: f64,
    /// Print one JSON object.
    #[arg(long)]
    pub json: bool,
    /// Write chaos.json and deviation.svg (deviation over time, faults marked) here.
    #[arg(long)]
    pub report: Option<PathBuf>,
    /// Write the faulted flight's log (ULog) to this file: its logged messages name every
    /// restart and given-up role.
    #[arg(long)]
    pub log: Option<PathBuf>,
}

/// A role by name (the chaos plan refuses the ones that are never restarted, saying why).
fn parse_role(s: &str) -> Result<Role, String> {
    Role::parse_name(s.trim())
}

/// Runs `rtflight chaos`.
pub fn run(args: &ChaosArgs) -> Result<ExitCode, String> {
    let mut stack = args.stack.clone();
    stack.settle_deprecated("rtflight chaos");
    let options = ChaosOptions {
        fly: FlyOptions {
            stack,
            report: args.report.clone(),
            log: args.log.clone(),
            ..FlyOptions::default()
        },
        kills: args.kills,
        seed: args.seed,
        roles: args
            .roles
            .clone()
            .unwrap_or_else(|| Role::CAUSAL_ORDER.to_vec()),
        signal: args.signal,
        downtime_ms: args.downtime_ms,
        sensors: {
            let all = SensorChaos::default();
            SensorChaos {
                count: args.sensor_faults,
                sensors: args.sensors.clone().unwrap_or(all.sensors),
                failures: args.failures.clone().unwrap_or(all.failures),
                duration_s: args.sensor_fault_duration,
            }
        },
    };
    let report = chaos(&options).map_err(|e| e.to_string())?;
    if args.json {
        println!("{}", report.to_json());
    } else {
        report.print();
    }
    Ok(ExitCode::from(report.exit_code()))
}
