//! Flight logs (ULog): the writer `rtflight sim --log` uses, and `rtflight log`, which reads
//! a log back (`info`: topics, rates, duration, dropouts, messages; `plot`: the SVG plots a
//! tuner looks at first).

use clap::Subcommand;
use rtflight_config::{Config, Overrides};
use rtflight_laws::control::control_math::AttitudeSetpointConversion;
use rtflight_laws::named::Named;
use rtflight_laws::sim::TopicStore;
use rtflight_laws::stages::position::MissionTrajectory;
use rtflight_ulog::Ulog;
use rtflight_ulog::flight_log::{self, StepLogger};
use std::io::Write as _;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

/// Bytes buffered before a write to the file.
const FLUSH_BYTES: usize = 256 * 1024;

/// Writes the in-process reference's topics after each step: the same topics, formats and
/// timestamps as the logger process, so a `sim` log and a lockstep `fly` log compare.
pub struct SimLog {
    path: PathBuf,
    file: std::fs::File,
    buffer: Vec<u8>,
    logger: StepLogger,
}

impl SimLog {
    /// Creates `path` and writes the definitions.
    pub fn create(path: &Path, config: &Config) -> Result<Self, String> {
        let file = std::fs::File::create(path)
            .map_err(|e| format!("cannot create the log {}: {e}", path.display()))?;
        let mut buffer = Vec::with_capacity(FLUSH_BYTES * 2);
        flight_log::write_definitions(&mut buffer, &rtflight_logger::definitions(config, 0))
            .map_err(|e| e.to_string())?;
        Ok(Self {
            path: path.to_owned(),
            file,
            buffer,
            logger: StepLogger::new(
                rtflight_ulog::topics::log_intervals_us(config).map_err(|e| e.to_string())?,
            ),
        })
    }

    /// Logs every topic `store` holds from `step`.
    pub fn step(&mut self, step: u64, store: &TopicStore) -> Result<(), String> {
        self.logger
            .step(&mut self.buffer, step, store)
            .map_err(|e| e.to_string())?;
        if self.buffer.len() >= FLUSH_BYTES {
            self.flush()?;
        }
        Ok(())
    }

    fn flush(&mut self) -> Result<(), String> {
        self.file
            .write_all(&self.buffer)
            .map_err(|e| format!("cannot write the log {}: {e}", self.path.display()))?;
        self.buffer.clear();
        Ok(())
    }

    /// Writes what is buffered and closes the file.
    pub fn finish(mut self) -> Result<PathBuf, String> {
        self.flush()?;
        self.file
            .sync_all()
            .map_err(|e| format!("cannot write the log {}: {e}", self.path.display()))?;
        Ok(self.path)
    }
}

/// `rtflight log` commands.
#[derive(Subcommand, Debug, Clone)]
pub enum LogCommand {
    /// Topics, sample counts and rates, duration, dropouts and logged messages of a log.
    Info {
        /// The ULog file.
        file: PathBuf,
    },
    /// Feed a logged flight's inputs through a law again, with the log's parameters
    /// overridden by `--param`, and write its new outputs beside the logged ones (CSV).
    Replay {
        /// The ULog file.
        file: PathBuf,
        /// The law: `attitude` (PX4's attitude and rate controllers) or `position` (PX4's
        /// position controller and mission task).
        #[arg(long, value_enum)]
        law: ReplayLaw,
        /// A parameter change, `NAME=VALUE` (PX4 name); repeatable.
        #[arg(long = "param", value_name = "NAME=VALUE")]
        params: Vec<String>,
        /// The configuration the law is built from before the log's parameters are applied
        /// (default: the embedded one).
        #[arg(long)]
        config: Option<PathBuf>,
        /// Where the CSV goes.
        #[arg(long)]
        out: PathBuf,
    },
    /// SVG plots: position and attitude against their setpoints, body rates, motor outputs,
    /// and loop timing (the interval between samples of the 800 Hz topics).
    Plot {
        /// The ULog file.
        file: PathBuf,
        /// Directory for the SVG files (created if missing).
        #[arg(long)]
        out: PathBuf,
    },
}

/// Laws `rtflight log replay` can feed.
#[derive(clap::ValueEnum, Debug, Clone, Copy, PartialEq, Eq)]
pub enum ReplayLaw {
    /// PX4's attitude and rate controllers (the attitude process): angular velocity,
    /// attitude, attitude setpoint, status and the allocator's feedback in; torque and thrust
    /// setpoints out.
    Attitude,
    /// PX4's position controller with the mission flight task (the position process): local
    /// position, setpoint triplet and status in; the attitude setpoint out.
    Position,
}

/// The configuration a replay builds its law from: `base`, with the flight's overrides in
/// their one order — the position law's choices and every parameter the log recorded, then
/// the user's changes — validated as a file is.
fn replay_config(base: Option<&Path>, log: &Ulog, changes: &[String]) -> Result<Config, String> {
    let mut config = match base {
        Some(p) => Config::load(p),
        None => Config::embedded_default(),
    }
    .map_err(|e| e.to_string())?;
    // The setpoint generation and attitude conversion flown (logs before they were recorded
    // keep the base configuration's).
    let text = |key: &str| match log.info(key) {
        Some(rtflight_ulog::reader::Value::Text(v)) => Ok(Some(v.as_str())),
        Some(other) => Err(format!("the log's {key} is not text: {other:?}")),
        None => Ok(None),
    };
    // A decimated log holds a loop's inputs at PX4's logging intervals, not each step's:
    // replaying it would hold stale inputs between samples. (Logs before the profile was
    // recorded are full.)
    if let Some(profile) = text(rtflight_logger::INFO_LOG_PROFILE)?
        && profile != rtflight_config::LogProfile::Full.name()
    {
        return Err(format!(
            "the log was written with [logger] profile = {profile:?}, which logs a loop's inputs \
             at PX4's intervals, not at every step: a replay needs a log written with \
             [logger] profile = \"full\""
        ));
    }
    let trajectory = text(rtflight_logger::INFO_TRAJECTORY)?
        .map(|v| {
            MissionTrajectory::parse_name(v)
                .map_err(|e| format!("the log's {}: {e}", rtflight_logger::INFO_TRAJECTORY))
        })
        .transpose()?;
    let attitude_setpoint = text(rtflight_logger::INFO_ATTITUDE_SETPOINT)?
        .map(|v| {
            AttitudeSetpointConversion::parse_name(v)
                .map_err(|e| format!("the log's {}: {e}", rtflight_logger::INFO_ATTITUDE_SETPOINT))
        })
        .transpose()?;
    let mut flown = Overrides {
        trajectory,
        attitude_setpoint,
        params: Vec::new(),
    };
    for (name, value) in &log.params {
        if rtflight_logger::LOG_ONLY_PARAMS.contains(&name.as_str()) {
            continue;
        }
        match value {
            rtflight_ulog::reader::Value::Float(v) => flown.params.push((name.clone(), *v)),
            rtflight_ulog::reader::Value::Int(v) => flown.params.push((name.clone(), *v as f64)),
            _ => {}
        }
    }
    config
        .apply(&flown)
        .map_err(|e| format!("the log's parameters: {e}"))?;
    for change in changes {
        let (name, value) = change
            .split_once('=')
            .ok_or_else(|| format!("--param {change:?}: expected NAME=VALUE"))?;
        let v: f64 = value
            .trim()
            .parse()
            .map_err(|_| format!("--param {change:?}: {value:?} is not a number"))?;
        let user = Overrides {
            params: vec![(name.trim().to_owned(), v)],
            ..Overrides::default()
        };
        config
            .apply(&user)
            .map_err(|e| format!("--param {change:?}: {e}"))?;
    }
    Ok(config)
}

/// Reads and parses `path`.
pub fn read(path: &Path) -> Result<Ulog, String> {
    let bytes = std::fs::read(path).map_err(|e| format!("cannot read {}: {e}", path.display()))?;
    Ulog::parse(&bytes).map_err(|e| format!("{}: {e}", path.display()))
}

/// Runs a `rtflight log` command.
pub fn run(command: &LogCommand) -> Result<ExitCode, String> {
    match command {
        LogCommand::Info { file } => {
            let log = read(file)?;
            print!("{}", info_text(&log));
            Ok(ExitCode::SUCCESS)
        }
        LogCommand::Replay {
            file,
            law,
            params,
            config,
            out,
        } => {
            let log = read(file)?;
            let config = replay_config(config.as_deref(), &log, params)?;
            let (s, what) = match law {
                ReplayLaw::Attitude => (
                    crate::replay::replay_attitude(&log, &config, out)?,
                    ("attitude", "torque"),
                ),
                ReplayLaw::Position => (
                    crate::replay::replay_position(&log, &config, out)?,
                    ("position", "attitude quaternion"),
                ),
            };
            println!(
                "replayed {} {} steps: {} differ from the log; max |Δ {}| {:e}, max |Δ thrust| {:e}; {}",
                s.steps,
                what.0,
                s.steps_differing,
                what.1,
                s.max_diff,
                s.max_thrust_diff,
                out.display()
            );
            Ok(ExitCode::SUCCESS)
        }
        LogCommand::Plot { file, out } => {
            let log = read(file)?;
            std::fs::create_dir_all(out)
                .map_err(|e| format!("cannot create {}: {e}", out.display()))?;
            for path in plot(&log, out)? {
                println!("{}", path.display());
            }
            Ok(ExitCode::SUCCESS)
        }
    }
}

/// Most points per line in a plot (longer series are decimated evenly).
const MAX_POINTS: usize = 4000;

/// `(time [s], value)` of `field` of `topic`, decimated to [`MAX_POINTS`], `value` mapped
/// by `f`.
fn series(
    log: &Ulog,
    topic: &str,
    field: &str,
    f: impl Fn(f64) -> f64,
) -> Result<Vec<(f64, f64)>, String> {
    let sub = log
        .topic(topic)
        .ok_or_else(|| format!("the log has no {topic}"))?;
    let values = sub
        .values(field)
        .ok_or_else(|| format!("{topic} has no field {field}"))?;
    let step = values.len().div_ceil(MAX_POINTS).max(1);
    Ok(sub
        .timestamps()
        .iter()
        .zip(values)
        .step_by(step)
        .map(|(t, v)| (*t as f64 * 1e-6, f(v)))
        .collect())
}

/// Roll, pitch, yaw [deg] of every sample of the quaternion field `q` (w, x, y, z) of `topic`.
fn euler_series(log: &Ulog, topic: &str, q: &str) -> Result<[Vec<(f64, f64)>; 3], String> {
    let c: Vec<Vec<(f64, f64)>> = (0..4)
        .map(|i| series(log, topic, &format!("{q}[{i}]"), |v| v))
        .collect::<Result<_, _>>()?;
    let mut out = [Vec::new(), Vec::new(), Vec::new()];
    for (((&(t, w), &(_, x)), &(_, y)), &(_, z)) in c[0].iter().zip(&c[1]).zip(&c[2]).zip(&c[3]) {
        let roll = (2.0 * (w * x + y * z)).atan2(1.0 - 2.0 * (x * x + y * y));
        let pitch = (2.0 * (w * y - z * x)).clamp(-1.0, 1.0).asin();
        let yaw = (2.0 * (w * z + x * y)).atan2(1.0 - 2.0 * (y * y + z * z));
        for (k, a) in [roll, pitch, yaw].into_iter().enumerate() {
            out[k].push((t, a.to_degrees()));
        }
    }
    Ok(out)
}

/// Intervals between consecutive samples of `topic` [µs] against time [s].
fn intervals(log: &Ulog, topic: &str) -> Result<Vec<(f64, f64)>, String> {
    let t = log
        .topic(topic)
        .ok_or_else(|| format!("the log has no {topic}"))?
        .timestamps();
    let step = t.len().div_ceil(MAX_POINTS).max(1);
    Ok(t.windows(2)
        .step_by(step)
        .map(|w| (w[1] as f64 * 1e-6, w[1].saturating_sub(w[0]) as f64))
        .collect())
}

/// Writes the plots of `log` into `dir`; returns their paths.
pub fn plot(log: &Ulog, dir: &Path) -> Result<Vec<PathBuf>, String> {
    use rtflight_launcher::report::line_chart;
    let id = |v: f64| v;
    let mut written = Vec::new();
    let mut chart = |name: &str, caption: &str, y: &str, lines: Vec<(String, Vec<(f64, f64)>)>| {
        let path = dir.join(name);
        line_chart(&path, caption, "time [s]", y, lines).map_err(|e| e.to_string())?;
        written.push(path);
        Ok::<(), String>(())
    };
    let mut position = Vec::new();
    for axis in ["x", "y", "z"] {
        position.push((
            axis.to_string(),
            series(log, "vehicle_local_position", axis, id)?,
        ));
        position.push((
            format!("{axis} setpoint"),
            series(
                log,
                "position_setpoint_triplet",
                &format!("current.{axis}"),
                id,
            )?,
        ));
        // What the position loop flew towards (the trajectory generator's output).
        position.push((
            format!("{axis} trajectory"),
            series(log, "vehicle_local_position_setpoint", axis, id)?,
        ));
    }
    chart(
        "position.svg",
        "Local position (NED) against the navigator's setpoint and the trajectory",
        "[m]",
        position,
    )?;
    let estimate = euler_series(log, "vehicle_attitude", "q")?;
    let setpoint = euler_series(log, "vehicle_attitude_setpoint", "q_d")?;
    let mut attitude = Vec::new();
    for (k, (e, s)) in estimate.into_iter().zip(setpoint).enumerate() {
        let name = ["roll", "pitch", "yaw"][k];
        attitude.push((name.to_owned(), e));
        attitude.push((format!("{name} setpoint"), s));
    }
    chart(
        "attitude.svg",
        "Attitude against its setpoint",
        "[deg]",
        attitude,
    )?;
    let rates = ["x", "y", "z"]
        .iter()
        .enumerate()
        .map(|(i, axis)| {
            series(
                log,
                "vehicle_angular_velocity",
                &format!("xyz[{i}]"),
                f64::to_degrees,
            )
            .map(|s| (format!("{axis} rate"), s))
        })
        .collect::<Result<Vec<_>, _>>()?;
    chart("rates.svg", "Body rates (estimated)", "[deg/s]", rates)?;
    let mut motors = Vec::new();
    for i in 0..12 {
        let s = series(log, "actuator_motors", &format!("control[{i}]"), id)?;
        if s.iter().any(|(_, v)| v.is_finite()) {
            motors.push((format!("motor {i}"), s));
        }
    }
    chart("motors.svg", "Motor commands (normalised)", "[-]", motors)?;
    let timing = vec![
        (
            "sensor_combined".to_owned(),
            intervals(log, "sensor_combined")?,
        ),
        (
            "vehicle_angular_velocity".to_owned(),
            intervals(log, "vehicle_angular_velocity")?,
        ),
    ];
    chart(
        "timing.svg",
        "Loop timing: interval between samples",
        "[µs]",
        timing,
    )?;
    Ok(written)
}

/// The `info` report.
pub fn info_text(log: &Ulog) -> String {
    use std::fmt::Write as _;
    let mut out = String::new();
    let stamps: Vec<u64> = log
        .subscriptions
        .iter()
        .flat_map(|s| {
            let t = s.timestamps();
            [t.first().copied(), t.last().copied()]
        })
        .flatten()
        .collect();
    let first = stamps.iter().min().copied().unwrap_or(0);
    let last = stamps.iter().max().copied().unwrap_or(0);
    let duration = (last - first) as f64 * 1e-6;
    let name = log
        .info("sys_name")
        .map_or_else(|| "?".to_owned(), |v| v.to_string());
    let _ = writeln!(
        out,
        "{name} log: {:.1} s, {} topics, {} parameters, {} logged messages",
        duration,
        log.subscriptions.len(),
        log.params.len(),
        log.logged.len()
    );
    let _ = writeln!(out, "{:<40} {:>9} {:>10}", "topic", "samples", "rate [Hz]");
    for s in &log.subscriptions {
        // Over the topic's own span: a topic that starts late or stops early (the actuator's
        // idle outputs after a real-time flight) still shows its rate.
        let t = s.timestamps();
        let span = match (t.first(), t.last()) {
            (Some(a), Some(b)) if b > a => (b - a) as f64 * 1e-6,
            _ => 0.0,
        };
        let rate = if span > 0.0 {
            (s.len() - 1) as f64 / span
        } else {
            0.0
        };
        let _ = writeln!(out, "{:<40} {:>9} {:>10.1}", s.name, s.len(), rate);
    }
    let lost: u64 = log.dropouts.iter().map(|(_, ms)| u64::from(*ms)).sum();
    let _ = writeln!(out, "dropouts: {} ({} ms lost)", log.dropouts.len(), lost);
    if let Some(at) = log.truncated_at {
        let _ = writeln!(
            out,
            "cut short: the file ends inside a message at byte {at} (read up to it)"
        );
    }
    for m in &log.logged {
        let _ = writeln!(
            out,
            "[{:>9.3} s] {} {}",
            m.timestamp_us.saturating_sub(first) as f64 * 1e-6,
            level_name(m.level),
            m.text
        );
    }
    out
}

fn level_name(level: u8) -> &'static str {
    match level {
        b'0' => "EMERGENCY",
        b'1' => "ALERT",
        b'2' => "CRITICAL",
        b'3' => "ERROR",
        b'4' => "WARNING",
        b'5' => "NOTICE",
        b'6' => "INFO",
        b'7' => "DEBUG",
        _ => "?",
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A log of only its definitions, written from `config`.
    fn log_of(config: &Config) -> Ulog {
        let mut bytes = Vec::new();
        flight_log::write_definitions(&mut bytes, &rtflight_logger::definitions(config, 0))
            .unwrap();
        Ulog::parse(&bytes).unwrap()
    }

    #[test]
    fn a_replay_flies_the_logged_setpoint_generation_and_attitude_conversion() {
        let mut flown = Config::embedded_default().unwrap();
        // A decimated log is refused, naming the profile to log with.
        let e = replay_config(None, &log_of(&flown), &[]).unwrap_err();
        assert!(e.contains("[logger] profile = \"full\""), "{e}");
        flown.logger.profile = rtflight_config::LogProfile::Full;
        flown.position.trajectory = MissionTrajectory::V165;
        flown.position.attitude_setpoint = AttitudeSetpointConversion::Linearized;
        let config = replay_config(None, &log_of(&flown), &[]).unwrap();
        assert_eq!(config.position.trajectory, MissionTrajectory::V165);
        assert_eq!(
            config.position.attitude_setpoint,
            AttitudeSetpointConversion::Linearized
        );
        // A value no build knows is refused, naming the key.
        let mut bytes = Vec::new();
        let mut definitions = rtflight_logger::definitions(&flown, 0);
        for (key, value) in &mut definitions.info {
            if *key == rtflight_logger::INFO_TRAJECTORY {
                *value = "v9".to_owned();
            }
        }
        flight_log::write_definitions(&mut bytes, &definitions).unwrap();
        let e = replay_config(None, &Ulog::parse(&bytes).unwrap(), &[]).unwrap_err();
        assert!(
            e.contains("rtflight_trajectory") && e.contains("\"v9\" is not"),
            "{e}"
        );
    }
}
