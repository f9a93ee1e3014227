//! `rtflight calibrate gyro|accel`: PX4's sensor calibrations against the live source of
//! `[sensors] source` (the IIO IMU, or the board's IMU stream), written into a configuration
//! file as `[sensors.calibration]` CAL_* values through `rtflight params import`'s editor
//! (comments kept, nothing written when anything is refused).
//!
//! - gyro: the vehicle at rest for `--seconds`; the mean raw rate is the offset
//!   (`rtflight_laws::calibration::GyroCalibrator`); a vehicle that moves is refused.
//! - accel: the vehicle held still on each of its six sides in any order; offsets and
//!   scales per axis (`AccelCalibrator`).

use clap::{Args, ValueEnum};
use rtflight_config::{BoardAutopilot, Config, SensorSource};
use rtflight_devices::iio::{BufferedImu, find_device};
use rtflight_laws::calibration::{
    ACCEL_SIDES, AccelCalibrator, AtRestLimits, CalibrationRefused, GyroCalibrator,
};
use rtflight_laws::math::Vec3;
use rtflight_laws::model::ImuSample;
use rtflight_link::mavlink::MessageData;
use rtflight_link::mavlink::dialects::common::{HIGHRES_IMU_DATA, SCALED_IMU_DATA};
use rtflight_link::sensor_stream::SensorStreamDecoder;
use rtflight_link::{Link, LinkOptions};
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::{Duration, Instant};

/// Which sensor.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum Sensor {
    /// Gyro offsets, at rest (CAL_GYRO0_*OFF).
    Gyro,
    /// Accelerometer offsets and scales, six sides (CAL_ACC0_*OFF, CAL_ACC0_*SCALE).
    Accel,
}

/// Options of `rtflight calibrate`.
#[derive(Args, Debug)]
pub struct CalibrateArgs {
    /// The sensor to calibrate.
    pub sensor: Sensor,
    /// The configuration naming the source (`[sensors] source = "iio"` or `"board"`).
    #[arg(long)]
    pub config: PathBuf,
    /// Where to write the calibrated configuration (default: the --config file itself).
    #[arg(short, long)]
    pub output: Option<PathBuf>,
    /// Gyro: seconds of stillness to average.
    #[arg(long, default_value_t = 5.0)]
    pub seconds: f64,
    /// Give up after this many seconds.
    #[arg(long, default_value_t = 180.0)]
    pub timeout: f64,
}

/// The live source's raw IMU samples (sensor axes, before any calibration).
enum RawImu {
    Iio(BufferedImu),
    Board {
        link: Link,
        decoder: SensorStreamDecoder,
        board: (u8, u8),
        message_id: u32,
        interval_us: f32,
        asked: Option<Instant>,
    },
}

impl RawImu {
    fn open(config: &Config) -> Result<Self, String> {
        let physics_hz = config.schedule.physics_hz;
        match config.sensor_source().map_err(|e| e.to_string())? {
            SensorSource::Iio => {
                let d = config.iio_devices().map_err(|e| e.to_string())?;
                let dir = find_device(&d.sysfs, &d.imu).map_err(|e| e.to_string())?;
                Ok(Self::Iio(
                    BufferedImu::open(&dir, &d.dev, &d.trigger).map_err(|e| e.to_string())?,
                ))
            }
            SensorSource::Board => {
                let b = config.board_link().map_err(|e| e.to_string())?;
                let mut options = LinkOptions::new(b.system_id, 191);
                options.inbox = 4096;
                let link = Link::open(b.endpoint.clone(), options)?;
                let message_id = match b.autopilot {
                    BoardAutopilot::Px4 => HIGHRES_IMU_DATA::ID,
                    BoardAutopilot::ArduPilot => SCALED_IMU_DATA::ID,
                };
                Ok(Self::Board {
                    link,
                    decoder: SensorStreamDecoder::new(),
                    board: (b.system_id, b.component_id),
                    message_id,
                    interval_us: 1e6 / physics_hz as f32,
                    asked: None,
                })
            }
            other => Err(format!(
                "calibration reads a real sensor source; [sensors] source is \"{}\": set \"iio\" or \"board\"",
                other.name()
            )),
        }
    }

    /// The next raw sample and its time [ns], waiting up to 20 ms.
    fn next(&mut self, out: &mut Vec<(ImuSample, u64)>) -> Result<(), String> {
        match self {
            Self::Iio(imu) => {
                imu.read(20, |s| {
                    let f = |v: [f64; 3]| Vec3::new(v[0] as f32, v[1] as f32, v[2] as f32);
                    out.push((
                        ImuSample {
                            gyro: f(s.gyro),
                            accel: f(s.accel),
                        },
                        u64::try_from(s.timestamp_ns).unwrap_or(0),
                    ));
                })
                .map_err(|e| format!("{}: {e}", imu.device().display()))?;
            }
            Self::Board {
                link,
                decoder,
                board,
                message_id,
                interval_us,
                asked,
            } => {
                if asked.is_none_or(|t| t.elapsed() > Duration::from_secs(1)) {
                    *asked = Some(Instant::now());
                    link.send(&rtflight_link::messages::set_message_interval(
                        board.0,
                        board.1,
                        *message_id,
                        *interval_us,
                    ));
                }
                if let Some((header, message)) = link.recv_timeout(Duration::from_millis(20))
                    && header.system_id == u32::from(board.0)
                    && let Ok(Some(s)) = decoder.accept(&message)
                    && let Some(imu) = s.imu
                {
                    out.push((imu, s.time_ns));
                }
            }
        }
        Ok(())
    }
}

/// The QGroundControl `.params` lines of `values`, for `import_params`.
fn params_text(values: &[(&str, f32)]) -> String {
    values
        .iter()
        .map(|(name, v)| format!("1\t1\t{name}\t{v}\t9\n"))
        .collect()
}

/// Runs `rtflight calibrate`.
pub fn run(args: &CalibrateArgs) -> Result<ExitCode, String> {
    let name = args.config.display().to_string();
    let text =
        std::fs::read_to_string(&args.config).map_err(|e| format!("{name}: cannot read: {e}"))?;
    let config = Config::parse(&text, &name).map_err(|e| e.to_string())?;
    let mut imu = RawImu::open(&config)?;
    let limits = AtRestLimits::default();
    let deadline = Instant::now() + Duration::from_secs_f64(args.timeout.max(1.0));
    let mut batch = Vec::new();
    let values: Vec<(&str, f32)> = match args.sensor {
        Sensor::Gyro => {
            eprintln!(
                "rtflight calibrate gyro: hold the vehicle still for {:.0} s",
                args.seconds
            );
            let mut c = GyroCalibrator::new(limits, (args.seconds.max(1.0) * 1e9) as u64);
            let offset = 'done: loop {
                if Instant::now() > deadline {
                    return Err("no calibration before --timeout: is the source streaming?".into());
                }
                batch.clear();
                imu.next(&mut batch)?;
                for (s, t) in &batch {
                    match c.accept(s, *t) {
                        Ok(Some(o)) => break 'done o,
                        Ok(None) => {}
                        Err(e @ CalibrationRefused::Moved(_)) => {
                            return Err(format!("gyro calibration refused: {e} (nothing written)"));
                        }
                    }
                }
            };
            vec![
                ("CAL_GYRO0_XOFF", offset.x),
                ("CAL_GYRO0_YOFF", offset.y),
                ("CAL_GYRO0_ZOFF", offset.z),
            ]
        }
        Sensor::Accel => {
            eprintln!(
                "rtflight calibrate accel: hold the vehicle still on each side for 2 s, in any order: {}",
                ACCEL_SIDES.join(", ")
            );
            let mut c = AccelCalibrator::new(limits, 9.806_65);
            let (offset, scale) = loop {
                if Instant::now() > deadline {
                    let missing: Vec<&str> = ACCEL_SIDES
                        .iter()
                        .zip(c.measured())
                        .filter(|(_, m)| !m)
                        .map(|(s, _)| *s)
                        .collect();
                    return Err(format!(
                        "accelerometer calibration incomplete before --timeout: {} still to measure (nothing written)",
                        missing.join(", ")
                    ));
                }
                batch.clear();
                imu.next(&mut batch)?;
                for (s, t) in &batch {
                    if let Some(side) = c.accept(s, *t) {
                        let left = c.measured().iter().filter(|m| !**m).count();
                        eprintln!("  {} measured, {left} to go", ACCEL_SIDES[side]);
                    }
                }
                if let Some(r) = c.result() {
                    break r;
                }
            };
            vec![
                ("CAL_ACC0_XOFF", offset.x),
                ("CAL_ACC0_YOFF", offset.y),
                ("CAL_ACC0_ZOFF", offset.z),
                ("CAL_ACC0_XSCALE", scale.x),
                ("CAL_ACC0_YSCALE", scale.y),
                ("CAL_ACC0_ZSCALE", scale.z),
            ]
        }
    };
    let imported =
        rtflight_config::import_params(&text, &name, &params_text(&values), "calibration")
            .map_err(|e| format!("{e} (nothing written)"))?;
    let out = args.output.as_ref().unwrap_or(&args.config);
    std::fs::write(out, &imported.toml)
        .map_err(|e| format!("{}: cannot write: {e}", out.display()))?;
    for (n, v) in &values {
        println!("{n} = {v}");
    }
    eprintln!("{}: [sensors.calibration] written", out.display());
    Ok(ExitCode::SUCCESS)
}
