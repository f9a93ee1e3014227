//! `rtflight-plant --serve-board ADDRESS` (or `config`: `[sensors.board] serve`): the built-in
//! plant playing an autopilot board — the world of `rtflight fly --simulator board`, standing
//! in for the board the board source reads on a real vehicle. Real time only: a board has
//! its own clock, here the time since this process started.
//!
//! As the configured autopilot (`[sensors.board] autopilot`) does, it streams nothing it was
//! not asked for (MAV_CMD_SET_MESSAGE_INTERVAL, acknowledged with COMMAND_ACK), then per
//! physics step: PX4's HIGHRES_IMU (magnetometer and barometer flagged when new) or
//! ArduPilot's SCALED_IMU and SCALED_PRESSURE, and GPS_RAW_INT when a fix is due. It answers
//! TIMESYNC with its clock, and (ArduPilot) the parameters the rc-override check reads, set
//! as a board ready for it. It flies the motor frames it receives: HIL_ACTUATOR_CONTROLS, or
//! RC_CHANNELS_OVERRIDE as RCIN passthrough.

use clap::Parser;
use rtflight_config::BoardAutopilot;
use rtflight_laws::model::MAX_ROTORS;
use rtflight_laws::stages::ActuatorOutputs;
use rtflight_laws::stages::plant::PlantStage;
use rtflight_link::mavlink::MessageData;
use rtflight_link::mavlink::dialects::common::{
    COMMAND_ACK_DATA, GPS_RAW_INT_DATA, HIGHRES_IMU_DATA, MavAutopilot, MavCmd, MavParamType,
    MavResult, PARAM_VALUE_DATA, SCALED_IMU_DATA, SCALED_PRESSURE_DATA, TIMESYNC_DATA,
};
use rtflight_link::sensor_stream::encode;
use rtflight_link::{Link, LinkOptions, MavMessage, hil};
use rtflight_runtime::StackArgs;
use rtflight_runtime::clock::{monotonic_ns, sleep_until_ns};
use rtflight_runtime::signals;
use rtflight_runtime::trajectory::TrajectoryWriter;
use std::process::ExitCode;
use std::time::Duration;

/// Waiting for messages stops this long before a step's deadline [ns]; the rest is slept
/// precisely.
const WAKE_MARGIN_NS: u64 = 200_000;

/// The stand-in's command line.
#[derive(Parser, Debug, Clone)]
#[command(about = "rtflight's built-in plant playing an autopilot board's MAVLink sensor stream")]
struct ServeBoardArgs {
    /// Serve here (udpin:, udpout:, tcpin:, tcpout:, serial:); "config" takes
    /// `[sensors.board] serve`.
    #[arg(long)]
    serve_board: String,
    #[command(flatten)]
    stack: StackArgs,
    /// Stop after this much simulated time [s].
    #[arg(long)]
    duration: Option<f64>,
    /// Also play the companion's IIO sensors: the tree at `[sensors.iio] sysfs` and `dev`
    /// (IMU FIFO, barometer and magnetometer files), removed at exit.
    #[arg(long)]
    serve_iio: bool,
    /// Also play a u-blox GPS receiver for gpsd at `[sensors.gps] serve` (TCP).
    #[arg(long)]
    serve_gps: bool,
    /// IIO: write every Nth IMU scan in two pieces (the reader sees short reads).
    #[arg(long, default_value_t = 0, hide = true)]
    iio_split_every: u64,
    /// IIO: a gyro that reads this offset, X,Y,Z [rad/s] (for `rtflight calibrate gyro`).
    #[arg(long, value_parser = parse_vec3, hide = true)]
    iio_gyro_offset: Option<[f64; 3]>,
    /// IIO: an accelerometer that reads truth/scale + offset: offset X,Y,Z [m/s²].
    #[arg(long, value_parser = parse_vec3, hide = true)]
    iio_accel_offset: Option<[f64; 3]>,
    /// IIO: the accelerometer's scale error X,Y,Z.
    #[arg(long, value_parser = parse_vec3, hide = true)]
    iio_accel_scale: Option<[f64; 3]>,
    /// IIO: the sensor turned onto each of its six sides in turn, this many seconds each
    /// (for `rtflight calibrate accel`).
    #[arg(long, hide = true)]
    iio_tumble_s: Option<f64>,
}

/// `X,Y,Z`.
fn parse_vec3(text: &str) -> Result<[f64; 3], String> {
    let v: Vec<f64> = text
        .split(',')
        .map(|p| p.trim().parse::<f64>().map_err(|e| format!("{p:?}: {e}")))
        .collect::<Result<_, _>>()?;
    <[f64; 3]>::try_from(v).map_err(|_| format!("{text:?} is not X,Y,Z"))
}

/// Sensor axes of side `k` of `rtflight_laws::calibration::ACCEL_SIDES` (level, upside
/// down, y down, y up, x down, x up): body → sensor.
fn side_rotation(k: usize) -> rtflight_laws::math::Mat3 {
    const SIDES: [u32; 6] = [0, 8, 16, 20, 25, 24];
    rtflight_laws::calibration::Rotation::from_px4(SIDES[k % 6])
        .map_or_else(rtflight_laws::math::Mat3::identity, |r| r.0.transpose())
}

/// The stand-in u-blox receiver: a TCP listener, gpsd its client.
struct UbxServer {
    listener: std::net::TcpListener,
    clients: Vec<std::net::TcpStream>,
    fixes: u64,
}

impl UbxServer {
    fn open(address: &str) -> Result<Self, String> {
        let listener = std::net::TcpListener::bind(address)
            .map_err(|e| format!("cannot serve the GPS at {address}: {e}"))?;
        listener
            .set_nonblocking(true)
            .map_err(|e| format!("{address}: {e}"))?;
        Ok(Self {
            listener,
            clients: Vec::new(),
            fixes: 0,
        })
    }

    /// NAV-VELNED and NAV-PVT of `fix` (and NAV-SAT once a second at 5 Hz) to every client.
    fn send(&mut self, fix: &rtflight_laws::model::GpsSample) {
        use std::io::Write;
        while let Ok((c, _)) = self.listener.accept() {
            let _ = c.set_nodelay(true);
            self.clients.push(c);
        }
        let unix_s = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map_or(0.0, |d| d.as_secs_f64());
        let velned = rtflight_devices::ubx::nav_velned(unix_s, fix);
        let pvt = rtflight_devices::ubx::nav_pvt(unix_s, fix, encode::SATELLITES);
        let (sat, sat_len) = rtflight_devices::ubx::nav_sat(unix_s, encode::SATELLITES);
        let with_sky = self.fixes.is_multiple_of(5);
        self.fixes += 1;
        self.clients.retain_mut(|c| {
            let ok = c.write_all(&velned).is_ok() && c.write_all(&pvt).is_ok();
            ok && (!with_sky || c.write_all(&sat[..sat_len]).is_ok())
        });
    }
}

/// Runs the stand-in if the command line asks for it.
pub fn main_if_serving() -> Option<ExitCode> {
    if !std::env::args().any(|a| a == "--serve-board" || a.starts_with("--serve-board=")) {
        return None;
    }
    let args = ServeBoardArgs::parse();
    Some(match serve(&args) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("rtflight-plant: {e}");
            ExitCode::from(2)
        }
    })
}

/// The messages a board streams on request: (message id, interval [ns], next due [ns]).
#[derive(Debug, Default)]
struct Streams(Vec<(u32, u64, u64)>);

impl Streams {
    /// MAV_CMD_SET_MESSAGE_INTERVAL: −1 stops, 0 is the default (here: off), else µs.
    fn set(&mut self, id: u32, interval_us: f32, now: u64) {
        self.0.retain(|(i, _, _)| *i != id);
        if interval_us.is_finite() && interval_us > 0.0 {
            self.0
                .push((id, (f64::from(interval_us) * 1e3) as u64, now));
        }
    }

    /// `true` (and the next time booked) when message `id` is due at `now` (half an
    /// interval early counts: a step that woke a little early still sends).
    fn due(&mut self, id: u32, now: u64) -> bool {
        match self.0.iter_mut().find(|(i, _, _)| *i == id) {
            Some((_, interval, next)) if now + *interval / 2 >= *next => {
                // Keep the cadence; a late step does not shift every later one.
                *next = (*next + *interval).max(now.saturating_sub(*interval));
                true
            }
            _ => false,
        }
    }

    fn on(&self, id: u32) -> bool {
        self.0.iter().any(|(i, _, _)| *i == id)
    }
}

/// The parameters an ArduPilot board ready for rc-override reports (rtflight_link::board).
fn ardupilot_param(name: &str, motors: usize) -> Option<f32> {
    match name {
        "RC_OVERRIDE_TIME" => Some(0.3),
        "SYSID_MYGCS" => Some(f32::from(rtflight_config::ARDUPILOT_DEFAULT_GCS_SYSID)),
        _ => {
            let n: usize = name
                .strip_prefix("SERVO")?
                .strip_suffix("_FUNCTION")?
                .parse()
                .ok()?;
            // RCIN passthrough: RCIN1 is 51.
            (1..=motors).contains(&n).then_some(50.0 + n as f32)
        }
    }
}

#[allow(
    clippy::too_many_lines,
    reason = "one loop of a board: stream, answer, fly; split, its state would be passed around"
)]
fn serve(args: &ServeBoardArgs) -> Result<(), String> {
    let mut args = args.clone();
    rtflight_runtime::startup::prepare("rtflight-plant", &mut args.stack);
    let args = &args;
    if !args.stack.realtime {
        return Err(
            "--serve-board runs in real time (a board has its own clock): add --realtime"
                .to_owned(),
        );
    }
    let flight = args.stack.load().map_err(|e| e.to_string())?;
    let config = &flight.config;
    let params = flight.stack_params().map_err(|e| e.to_string())?;
    let endpoint = if args.serve_board == "config" {
        config.sensors_board.serve.clone()
    } else {
        rtflight_link::Endpoint::parse(&args.serve_board)?
    };
    let board = &config.sensors_board;
    let autopilot = board.autopilot;
    let schedule = params.schedule;
    let period_ns = schedule.step_period_ns();
    let motors = params.plant.vehicle.rotor_count;
    let channels: Vec<usize> = (0..motors).collect();
    let mapping = params.plant.esc;
    let mut stage = PlantStage::new(schedule, params.plant);
    let mut writer = match args.stack.truth_csv() {
        Some(path) => Some(
            TrajectoryWriter::create_with_period(path, false, period_ns)
                .map_err(|e| e.to_string())?,
        ),
        None => None,
    };
    let max_steps = args.duration.map_or(u64::MAX, |d| {
        (d * f64::from(schedule.rates().physics_hz)) as u64
    });
    let mut options = LinkOptions::new(board.system_id as u8, board.component_id as u8);
    options.autopilot = match autopilot {
        BoardAutopilot::Px4 => MavAutopilot::MAV_AUTOPILOT_PX4,
        BoardAutopilot::ArduPilot => MavAutopilot::MAV_AUTOPILOT_ARDUPILOTMEGA,
    };
    options.inbox = 4096;
    let link = Link::open(endpoint.clone(), options)?;
    eprintln!(
        "rtflight-plant: playing a {} board on {endpoint}",
        autopilot.name()
    );
    let boot = monotonic_ns();
    let board_ns = || monotonic_ns().saturating_sub(boot);
    let mut streams = Streams::default();
    let mut latest: Option<(u64, ActuatorOutputs)> = None;
    let mut last_mag = [0.0f32; 3];
    let mut last_baro_alt: Option<f32> = None;
    // The board's sensor axes: the body's turned back by the board rotation the source
    // applies (`[sensors.calibration]`).
    let to_sensor = config
        .sensor_calibration()
        .map_err(|e| e.to_string())?
        .rotation
        .transpose();
    let mut tree = if args.serve_iio {
        let d = config.iio_devices().map_err(|e| e.to_string())?;
        let t = rtflight_devices::iio_standin::StandinTree::create(
            &d.sysfs,
            &d.dev,
            [&d.imu, &d.baro, &d.mag],
            schedule.rates().physics_hz,
            args.iio_split_every,
        )
        .map_err(|e| e.to_string())?;
        eprintln!(
            "rtflight-plant: playing IIO devices {}, {}, {} in {}",
            d.imu,
            d.baro,
            d.mag,
            d.sysfs.display()
        );
        Some(t)
    } else {
        None
    };
    let mut ubx = if args.serve_gps {
        let address = config.gps_serve_address().map_err(|e| e.to_string())?;
        let u = UbxServer::open(&address)?;
        eprintln!("rtflight-plant: playing a u-blox GPS receiver on tcp {address}");
        Some(u)
    } else {
        None
    };
    let mut pending = rtflight_laws::model::SensorReadings::default();
    let (mut sent_imu, mut answered_timesync) = (0u64, 0u64);
    let t0 = monotonic_ns();
    let mut k = 0u64;
    while k < max_steps && !signals::stop_requested() && !signals::orphaned() {
        let out = stage.sample(k);
        let now = board_ns();
        let (time_usec, time_ms) = (now / 1000, (now / 1_000_000) as u32);
        // What the plant sampled since the last IMU message went out.
        pending.imu = out.sensors.imu;
        if let Some(m) = out.sensors.mag {
            last_mag = [m.field.x, m.field.y, m.field.z];
            pending.mag = Some(m);
        }
        if let Some(b) = out.sensors.baro {
            last_baro_alt = Some(b.altitude);
            pending.baro = Some(b);
        }
        match autopilot {
            BoardAutopilot::Px4 => {
                if streams.due(HIGHRES_IMU_DATA::ID, now) {
                    link.send(&encode::highres_imu(time_usec, &pending));
                    pending.mag = None;
                    pending.baro = None;
                    sent_imu += 1;
                }
            }
            BoardAutopilot::ArduPilot => {
                if streams.due(SCALED_IMU_DATA::ID, now) {
                    link.send(&encode::scaled_imu(time_ms, &pending, last_mag));
                    sent_imu += 1;
                }
                if let Some(alt) = last_baro_alt
                    && streams.due(SCALED_PRESSURE_DATA::ID, now)
                {
                    link.send(&encode::scaled_pressure(time_ms, alt));
                }
            }
        }
        if let Some(g) = &out.sensors.gps
            && streams.on(GPS_RAW_INT_DATA::ID)
        {
            link.send(&encode::gps_raw_int(time_usec, g));
        }
        if let Some(t) = tree.as_mut() {
            let side = args.iio_tumble_s.map_or(0, |s| {
                ((monotonic_ns() - t0) as f64 * 1e-9 / s.max(0.1)) as usize
            });
            let to_sensor = side_rotation(side) * to_sensor;
            let v = |x: rtflight_laws::math::Vec3| {
                let s = to_sensor * x;
                [f64::from(s.x), f64::from(s.y), f64::from(s.z)]
            };
            let i = &out.sensors.imu.primary();
            let (mut accel, mut gyro) = (v(i.accel), v(i.gyro));
            for a in 0..3 {
                gyro[a] += args.iio_gyro_offset.map_or(0.0, |o| o[a]);
                accel[a] = accel[a] / args.iio_accel_scale.map_or(1.0, |s| s[a])
                    + args.iio_accel_offset.map_or(0.0, |o| o[a]);
            }
            t.write_imu(accel, gyro, monotonic_ns() as i64);
            if let Some(b) = &out.sensors.baro {
                t.write_baro(hil::pressure_hpa(f64::from(b.altitude)) / 10.0);
            }
            if let Some(m) = &out.sensors.mag {
                t.write_mag(v(m.field));
            }
        }
        if let (Some(u), Some(g)) = (ubx.as_mut(), &out.sensors.gps) {
            u.send(g);
        }
        if let Some(w) = writer.as_mut() {
            w.push(k, &out.truth);
        }
        let deadline = t0 + (k + 1) * period_ns;
        {
            // What the board is told, handled as it arrives (TIMESYNC answered at once, as a
            // board's receiver thread does: an answer held back skews the clock offset).
            let mut handle = |from: rtflight_link::mavlink::MavHeader, message: MavMessage| {
                match message {
                    MavMessage::COMMAND_LONG(c)
                        if c.command == MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL =>
                    {
                        streams.set(c.param1 as u32, c.param2, board_ns());
                        link.send(&MavMessage::COMMAND_ACK(COMMAND_ACK_DATA {
                            command: c.command,
                            result: MavResult::MAV_RESULT_ACCEPTED,
                            progress: 0,
                            result_param2: 0,
                            target_system: from.system_id as u8,
                            target_component: from.component_id,
                        }));
                    }
                    MavMessage::TIMESYNC(t) if t.tc1 == 0 => {
                        answered_timesync += 1;
                        link.send(&MavMessage::TIMESYNC(TIMESYNC_DATA {
                            tc1: board_ns() as i64,
                            ts1: t.ts1,
                            target_system: from.system_id as u8,
                            target_component: from.component_id,
                        }));
                    }
                    MavMessage::PARAM_REQUEST_READ(r) if autopilot == BoardAutopilot::ArduPilot => {
                        if let Ok(name) = r.param_id.to_str()
                            && let Some(value) = ardupilot_param(name, motors)
                        {
                            link.send(&MavMessage::PARAM_VALUE(PARAM_VALUE_DATA {
                                param_value: value,
                                param_count: 1,
                                param_index: 0,
                                param_id: r.param_id,
                                param_type: MavParamType::MAV_PARAM_TYPE_REAL32,
                            }));
                        }
                    }
                    MavMessage::HIL_ACTUATOR_CONTROLS(c) => {
                        let o =
                            hil::outputs_from_controls(&c.controls, c.mode, &mapping, &channels);
                        latest = Some((k, o));
                    }
                    MavMessage::RC_CHANNELS_OVERRIDE(r) => {
                        // RCIN passthrough: the pulse widths go to the ESCs as they are; 0 and
                        // UINT16_MAX leave a channel as it was.
                        let values = [
                            r.chan1_raw,
                            r.chan2_raw,
                            r.chan3_raw,
                            r.chan4_raw,
                            r.chan5_raw,
                            r.chan6_raw,
                            r.chan7_raw,
                            r.chan8_raw,
                        ];
                        let mut o = latest.map_or(
                            ActuatorOutputs {
                                armed: false,
                                failsafe: false,
                                pwm_us: [mapping.pwm_disarmed; MAX_ROTORS],
                                count: motors as u8,
                            },
                            |(_, o)| o,
                        );
                        for (pwm, v) in o.pwm_us.iter_mut().zip(values).take(motors) {
                            if v != 0 && v != u16::MAX {
                                *pwm = v;
                            }
                        }
                        o.armed = o
                            .pwm_us
                            .iter()
                            .take(motors)
                            .any(|p| *p > mapping.pwm_disarmed);
                        latest = Some((k, o));
                    }
                    _ => {}
                }
            };
            loop {
                let remaining = deadline.saturating_sub(monotonic_ns());
                if remaining <= WAKE_MARGIN_NS || signals::stop_requested() {
                    break;
                }
                if let Some((from, message)) =
                    link.recv_timeout(Duration::from_nanos(remaining - WAKE_MARGIN_NS))
                {
                    handle(from, message);
                }
            }
            // The step's deadline itself by clock_nanosleep (a channel's timeout is coarser).
            while !sleep_until_ns(deadline) && !signals::stop_requested() {}
            while let Some((from, message)) = link.try_recv() {
                handle(from, message);
            }
        }
        let age = latest.map_or(0, |(at, _)| k.saturating_sub(at));
        stage.advance(latest.as_ref().map(|(_, o)| o), age);
        k += 1;
    }
    if let Some(w) = writer.take() {
        w.finish().map_err(|e| e.to_string())?;
    }
    if let Some(t) = tree.take() {
        eprintln!(
            "rtflight-plant: IIO: {} IMU scans written, {} dropped (no reader yet, or the FIFO full), {} split",
            t.written, t.dropped, t.split_writes
        );
        t.remove();
    }
    if let Some(u) = &ubx {
        eprintln!("rtflight-plant: GPS: {} u-blox fixes served", u.fixes);
    }
    let st = link.stats();
    eprintln!(
        "rtflight-plant: played the {} board for {k} steps: {sent_imu} IMU messages, {answered_timesync} TIMESYNC answers, {} messages sent, {} received, {} undecodable",
        autopilot.name(),
        st.sent,
        st.received,
        st.parse_errors,
    );
    Ok(())
}
