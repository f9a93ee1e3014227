//! `rtflight inject`: fail a sensor of a running stack now (PX4's `failure <sensor> <type>`),
//! for a duration or until `--failure ok`. The plant injects it at its next step and gives
//! the request back on `sensor_fault_applied` (a change of the sensor's state is also on its
//! events); this command waits for that answer and reports it.

use clap::Args;
use rtflight_laws::model::sensor_faults::{Failure, FaultySensor};
use rtflight_laws::named::Named;
use rtflight_msg as msg;
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::{Duration, Instant};

/// Options of `rtflight inject`.
#[derive(Args, Debug, Clone)]
pub struct InjectArgs {
    /// The sensor: gyro, accel, mag, baro or gps.
    #[arg(long, value_parser = FaultySensor::parse_name)]
    pub sensor: FaultySensor,
    /// How it fails: off, stuck, garbage, wrong, slow, delayed, intermittent, or ok (ends a
    /// fault).
    #[arg(long, value_parser = Failure::parse_name)]
    pub failure: Failure,
    /// Which of the sensor's instances, from 1 (the IMU has up to three: `[plant]
    /// SIM_IMU_COUNT`); 0, the default, every one (PX4's `failure -i`).
    #[arg(long, default_value_t = 0)]
    pub instance: u8,
    /// For how long [s]; 0 until `--failure ok`.
    #[arg(long, default_value_t = 0.0)]
    pub duration: f64,
    /// Configuration of the stack (its [vehicle] name selects it).
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Vehicle name of the stack (overrides the configuration's).
    #[arg(long)]
    pub vehicle: Option<String>,
}

/// How long the plant has to say it injected the fault.
const ANSWER_TIMEOUT: Duration = Duration::from_secs(3);

/// Runs `rtflight inject`.
pub fn run(args: &InjectArgs) -> Result<ExitCode, String> {
    iceoryx2::prelude::set_log_level(iceoryx2::prelude::LogLevel::Error);
    if !(args.duration.is_finite() && (0.0..=86_400.0).contains(&args.duration)) {
        return Err(format!(
            "--duration {} must be in [0, 86400] s",
            args.duration
        ));
    }
    let instances = match args.sensor {
        FaultySensor::Gyro | FaultySensor::Accel => rtflight_laws::model::sensors::MAX_IMUS,
        FaultySensor::Mag | FaultySensor::Baro | FaultySensor::Gps => 1,
    };
    if usize::from(args.instance) > instances {
        return Err(format!(
            "--instance {}: a vehicle has at most {instances} {} (0 = every one)",
            args.instance, args.sensor
        ));
    }
    let vehicle = crate::sim::vehicle_name(args.vehicle.as_deref(), args.config.as_deref())?;
    let node = msg::create_node(&vehicle, "rtflight-inject").map_err(|e| e.to_string())?;
    // Listen before asking: the answers are a queue without history.
    let applied =
        msg::subscriber::<msg::SensorFaultRequest>(&node, &vehicle, msg::SENSOR_FAULT_APPLIED)
            .map_err(|e| e.to_string())?;
    let requests = msg::publisher::<msg::SensorFaultRequest>(
        &node,
        &vehicle,
        <msg::SensorFaultRequest as msg::Wire>::NAME,
    )
    .map_err(|e| e.to_string())?;
    let request = msg::SensorFaultRequest::new(
        args.sensor,
        args.instance,
        args.failure,
        (args.duration * 1e3).round() as u32,
    );
    let reached = msg::send(&requests, msg::Header::default(), &request)
        .map_err(|e| format!("cannot send the request: {e:?}"))?;
    if reached == 0 {
        return Err(format!(
            "no stack of vehicle {vehicle:?} is running (no plant reads sensor faults)"
        ));
    }
    // The plant gives back every request it applied, whether it changed the sensor's state
    // (a new fault, one replacing another, `ok` on a healthy sensor) or not.
    let start = Instant::now();
    while start.elapsed() < ANSWER_TIMEOUT {
        while let Ok(Some(sample)) = applied.receive() {
            let answer: &msg::SensorFaultRequest = &sample;
            if (
                answer.sensor,
                answer.instance,
                answer.failure,
                answer.duration_ms,
            ) == (
                request.sensor,
                request.instance,
                request.failure,
                request.duration_ms,
            ) {
                println!(
                    "{vehicle}: {}{} {} at {:.3} s{}",
                    args.sensor,
                    match args.instance {
                        0 => String::new(),
                        n => format!(" {n}"),
                    },
                    args.failure,
                    answer.header.origin_timestamp_ns as f64 * 1e-9,
                    if args.failure != Failure::Ok && args.duration > 0.0 {
                        format!(" for {} s", args.duration)
                    } else {
                        String::new()
                    }
                );
                return Ok(ExitCode::SUCCESS);
            }
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    Err(format!(
        "the plant of vehicle {vehicle:?} did not say it injected {} {} within {} s (is its source the built-in plant?)",
        args.sensor,
        args.failure,
        ANSWER_TIMEOUT.as_secs()
    ))
}
