//! The iio sensor source and gpsd (issue 25), with the real processes and the real gpsd:
//! the built-in plant plays the companion's IIO devices (a sysfs tree and the IMU's node as
//! a FIFO in the kernel's layout) and a u-blox receiver; gpsd (Debian's, started by the
//! launcher) reads the receiver; the iio source in the plant's seat reads the devices and
//! gpsd; the actuator's MAVLink frames go back to the plant as the output board.
#![allow(
    clippy::panic,
    clippy::unwrap_used,
    clippy::expect_used,
    reason = "a test fails by panicking: an unwrap, expect or panic is its assertion, with the reason in the message"
)]

mod common;

use common::*;
use std::time::Duration;

/// A companion stack on the IIO devices of a scratch tree, gpsd and the world's receiver on
/// free ports, the motor frames to the world over UDP.
fn iio_config(
    tag: &str,
    extra: &[(&str, &str)],
) -> (String, std::path::PathBuf, std::path::PathBuf) {
    let root = temp_dir(&format!("{tag}-tree"));
    let (sysfs, dev) = (
        format!("\"{}\"", root.join("sys").display()),
        format!("\"{}\"", root.join("dev").display()),
    );
    let gpsd = format!("\"127.0.0.1:{}\"", free_tcp_port());
    let serve = format!("\"127.0.0.1:{}\"", free_tcp_port());
    let url = format!("\"udpout:127.0.0.1:{}\"", free_udp_port());
    let mut replace = vec![
        ("profile", "\"companion\""),
        ("[sensors] source", "\"iio\""),
        ("[sensors.iio] sysfs", sysfs.as_str()),
        ("[sensors.iio] dev", dev.as_str()),
        ("[sensors.gps] gpsd", gpsd.as_str()),
        ("[sensors.gps] serve", serve.as_str()),
        ("backend", "\"mavlink\""),
        ("[actuator.mavlink] url", url.as_str()),
    ];
    replace.extend_from_slice(extra);
    let (vehicle, config) = unique_config(tag, &replace);
    (vehicle, config, root)
}

/// The iio source's closing line.
fn closing_line(stderr: &str) -> &str {
    stderr
        .lines()
        .find(|l| l.starts_with("rtflight-bridge: iio "))
        .unwrap_or_else(|| panic!("no closing line:\n{stderr}"))
}

/// The number before `what` in `line`.
fn count(line: &str, what: &str) -> u64 {
    let at = line
        .find(what)
        .unwrap_or_else(|| panic!("{what:?} not in {line}"));
    line[..at]
        .split_whitespace()
        .last()
        .and_then(|n| n.trim_start_matches('(').parse().ok())
        .unwrap_or_else(|| panic!("no number before {what:?} in {line}"))
}

#[test]
fn the_stack_flies_the_survey_on_iio_devices_and_a_u_blox_receiver_read_by_the_real_gpsd() {
    let _heavy = heavy();
    let (vehicle, config, root) = iio_config("iiofly", &[]);
    let mut stack = Stack::fly(
        &vehicle,
        &config,
        &[
            "--json",
            "--realtime",
            "--simulator",
            "iio",
            "--duration",
            "34",
        ],
    );
    let out = stack.wait(Duration::from_secs(120));
    assert_eq!(out.code, Some(0), "{}\n{}", out.stdout, out.stderr);
    for said in [
        "rtflight-plant: playing IIO devices mpu9250, ms5611, ak8963",
        "rtflight-plant: playing a u-blox GPS receiver on tcp 127.0.0.1:",
        "rtflight-bridge: iio: IMU mpu9250",
        "the IIO sensors and the GPS pass every arming check",
    ] {
        assert!(
            out.stderr.contains(said),
            "{said:?} missing:\n{}",
            out.stderr
        );
    }
    let line = closing_line(&out.stderr);
    // Every scan whole and on our clock, every sysfs read good, every gpsd report used.
    for zero in [
        " non-finite",
        " timestamps off our clock",
        " going back",
        " sysfs errors",
        " not used",
    ] {
        assert_eq!(count(line, zero), 0, "{zero}: {line}");
    }
    assert!(count(line, " steps") > 15_000, "{line}");
    assert!(count(line, " barometer and") > 900, "{line}");
    assert!(count(line, " magnetometer reads") > 1800, "{line}");
    // gpsd's fixes at the receiver's 5 Hz, over one connection.
    assert!(count(line, " fixes") > 90, "{line}");
    assert_eq!(count(line, " connects"), 1, "{line}");
    let v = json(&out);
    assert_eq!(v["arming_refused"], serde_json::Value::Null, "{v}");
    assert!(v["waypoints_reached"].as_u64().unwrap() >= 1, "{v}");
    // The latency is measured from the kernel's timestamp of each scan.
    let e2e = &v["latency"]["end_to_end"]["e2e.imu_to_actuator"];
    assert!(e2e["count"].as_u64().unwrap() > 1000, "{e2e}");
    // The world removed its tree, and gpsd went with it.
    assert!(!root.join("sys/iio:device0").exists());
    assert!(!root.join("dev/iio:device0").exists());
    assert_nothing_left(&stack);
    // gpsd, reading this world's receiver, went with the world.
    let serve = std::fs::read_to_string(&config)
        .unwrap()
        .lines()
        .skip_while(|l| !l.starts_with("[sensors.gps]"))
        .find_map(|l| {
            l.strip_prefix("serve = \"")
                .map(|v| v.trim_end_matches('"').to_owned())
        })
        .unwrap();
    let left = processes_with(&format!("tcp://{serve}"));
    assert!(left.is_empty(), "gpsd left running: {left:?}");
}

#[test]
fn the_board_source_takes_its_gps_from_gpsd_when_told_and_does_not_ask_the_board_for_one() {
    let _heavy = heavy();
    let port = free_udp_port();
    let (url, serve) = (
        format!("\"udpout:127.0.0.1:{port}\""),
        format!("\"udpin:127.0.0.1:{port}\""),
    );
    let gpsd = format!("\"127.0.0.1:{}\"", free_tcp_port());
    let gps_serve = format!("\"127.0.0.1:{}\"", free_tcp_port());
    let (vehicle, config) = unique_config(
        "boardgpsd",
        &[
            ("profile", "\"companion\""),
            ("[sensors] source", "\"board\""),
            ("[sensors.board] url", &url),
            ("[sensors.board] serve", &serve),
            ("backend", "\"mavlink\""),
            ("[sensors.gps] source", "\"gpsd\""),
            ("[sensors.gps] gpsd", &gpsd),
            ("[sensors.gps] serve", &gps_serve),
        ],
    );
    let mut stack = Stack::fly(
        &vehicle,
        &config,
        &[
            "--json",
            "--realtime",
            "--simulator",
            "board",
            "--duration",
            "34",
        ],
    );
    let out = stack.wait(Duration::from_secs(120));
    assert_eq!(out.code, Some(0), "{}\n{}", out.stdout, out.stderr);
    assert!(
        out.stderr
            .contains("the board's sensors and outputs pass every arming check"),
        "{}",
        out.stderr
    );
    let gps = out
        .stderr
        .lines()
        .find(|l| l.starts_with("rtflight-bridge: gpsd at "))
        .unwrap_or_else(|| panic!("no gpsd line:\n{}", out.stderr));
    assert!(count(gps, " fixes") > 50, "{gps}");
    assert_eq!(count(gps, " not used"), 0, "{gps}");
    // The board was not asked for GPS_RAW_INT, so it sent none.
    assert!(
        !out.stderr.contains("GPS_RAW_INT"),
        "the board's GPS was used:\n{}",
        out.stderr
    );
    let v = json(&out);
    assert!(v["waypoints_reached"].as_u64().unwrap() >= 1, "{v}");
    assert_nothing_left(&stack);
}

#[test]
fn the_iio_world_and_source_refuse_what_they_cannot_fly_naming_why() {
    // --simulator iio without the iio source.
    let (vehicle, config) = unique_config("iionosrc", &[]);
    let mut stack = Stack::fly(&vehicle, &config, &["--realtime", "--simulator", "iio"]);
    let out = stack.wait(Duration::from_secs(30));
    assert_eq!(out.code, Some(2), "{}", out.stderr);
    assert!(
        out.stderr
            .contains("plays the devices that [sensors] source = \"iio\" reads"),
        "{}",
        out.stderr
    );
    // In lockstep.
    let (vehicle, config, _) = iio_config("iiolock", &[]);
    let mut stack = Stack::fly(&vehicle, &config, &["--simulator", "iio"]);
    let out = stack.wait(Duration::from_secs(30));
    assert_eq!(out.code, Some(2), "{}", out.stderr);
    assert!(out.stderr.contains("add --realtime"), "{}", out.stderr);
    // The GPS of the iio source is gpsd's, not a board's.
    let (vehicle, config, _) = iio_config("iiogpsboard", &[("[sensors.gps] source", "\"board\"")]);
    let mut stack = Stack::fly(&vehicle, &config, &["--realtime", "--simulator", "iio"]);
    let out = stack.wait(Duration::from_secs(30));
    assert_eq!(out.code, Some(2), "{}", out.stderr);
    assert!(
        out.stderr.contains("the iio source reads no board"),
        "{}",
        out.stderr
    );
    // A board rotation PX4 does not have.
    let (vehicle, config, _) = iio_config("iiorot", &[("SENS_BOARD_ROT", "41")]);
    let mut stack = Stack::fly(&vehicle, &config, &["--realtime", "--simulator", "iio"]);
    let out = stack.wait(Duration::from_secs(30));
    assert_eq!(out.code, Some(2), "{}", out.stderr);
    assert!(out.stderr.contains("SENS_BOARD_ROT"), "{}", out.stderr);
}

/// `rtflight-plant` playing the IIO devices of `config` alone (no stack), with the hidden
/// sensor-error flags `extra`; killed and reaped on drop.
struct Devices(std::process::Child);

impl Devices {
    fn start(config: &std::path::Path, root: &std::path::Path, extra: &[&str]) -> Self {
        require_stack_binaries();
        let plant =
            std::path::Path::new(env!("CARGO_BIN_EXE_rtflight")).with_file_name("rtflight-plant");
        let child = std::process::Command::new(plant)
            .args([
                "--serve-board",
                &format!("udpin:127.0.0.1:{}", free_udp_port()),
            ])
            .args(["--serve-iio", "--realtime", "--duration", "90", "--config"])
            .arg(config)
            .args(extra)
            .stderr(std::process::Stdio::null())
            .spawn()
            .expect("start rtflight-plant");
        let devices = Self(child);
        // The tree exists once the stand-in built it.
        let name = root.join("sys/iio:device0/name");
        let start = std::time::Instant::now();
        while !name.exists() {
            assert!(
                start.elapsed() < Duration::from_secs(20),
                "no IIO tree at {}",
                name.display()
            );
            std::thread::sleep(Duration::from_millis(20));
        }
        devices
    }
}

impl Drop for Devices {
    fn drop(&mut self) {
        // SIGTERM: the stand-in removes its tree; SIGKILL if it has not gone in 5 s.
        // SAFETY: signalling our own child, still unreaped.
        unsafe { libc::kill(self.0.id() as i32, libc::SIGTERM) };
        let start = std::time::Instant::now();
        while self.0.try_wait().ok().flatten().is_none() {
            if start.elapsed() > Duration::from_secs(5) {
                let _ = self.0.kill();
                let _ = self.0.wait();
                break;
            }
            std::thread::sleep(Duration::from_millis(20));
        }
    }
}

fn calibrate(args: &[&str], config: &std::path::Path) -> std::process::Output {
    std::process::Command::new(env!("CARGO_BIN_EXE_rtflight"))
        .arg("calibrate")
        .args(args)
        .arg("--config")
        .arg(config)
        .output()
        .expect("run rtflight calibrate")
}

/// The plant's constant gyro bias (SIM_GYR1_BIAS_*) in the default configuration [rad/s].
fn plant_gyro_bias() -> [f32; 3] {
    let p = common::default_config().plant;
    [p.SIM_GYR1_BIAS_X, p.SIM_GYR1_BIAS_Y, p.SIM_GYR1_BIAS_Z].map(|b| b as f32)
}

/// The value of `key` in a configuration file.
fn value_in(config: &std::path::Path, key: &str) -> f32 {
    let text = std::fs::read_to_string(config).unwrap();
    text.lines()
        .find_map(|l| l.strip_prefix(&format!("{key} = ")))
        .and_then(|v| v.split_whitespace().next())
        .and_then(|v| v.parse().ok())
        .unwrap_or_else(|| panic!("no {key} in\n{text}"))
}

#[test]
fn calibrate_gyro_finds_the_offset_of_a_live_iio_gyro_and_writes_it_into_the_configuration() {
    let _heavy = heavy();
    let (_, config, root) = iio_config("calgyro", &[]);
    let _devices = Devices::start(&config, &root, &["--iio-gyro-offset", "0.02,-0.01,0.005"]);
    let out = calibrate(&["gyro", "--seconds", "3", "--timeout", "30"], &config);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    // What is found is the stand-in's offset on top of the plant's own constant bias
    // (SIM_GYR1_BIAS_*, the IMU's that calibration exists for).
    let bias = plant_gyro_bias();
    for (key, offset, bias) in [
        ("CAL_GYRO0_XOFF", 0.02, bias[0]),
        ("CAL_GYRO0_YOFF", -0.01, bias[1]),
        ("CAL_GYRO0_ZOFF", 0.005, bias[2]),
    ] {
        let (got, want) = (value_in(&config, key), offset + bias);
        // The stand-in's gyro: 1 mrad/s steps, noise and the plant's bias walk.
        assert!((got - want).abs() < 0.0015, "{key} = {got}, want {want}");
    }
    // The written file is a configuration that applies the offsets.
    let check = std::process::Command::new(env!("CARGO_BIN_EXE_rtflight"))
        .arg("check-config")
        .arg(&config)
        .output()
        .unwrap();
    assert!(
        check.status.success(),
        "{}",
        String::from_utf8_lossy(&check.stderr)
    );
}

#[test]
fn calibrate_accel_recovers_offsets_and_scales_from_six_sides_of_a_live_iio_accelerometer() {
    let _heavy = heavy();
    // The stand-in's errors alone: the plant's accelerometer ideal (its bias and scale errors
    // would add to the stand-in's in ways the six sides do not separate).
    let (_, config, root) = iio_config(
        "calaccel",
        &[
            ("SIM_ACC1_BIAS_X", "0.0"),
            ("SIM_ACC1_BIAS_Y", "0.0"),
            ("SIM_ACC1_BIAS_Z", "0.0"),
            ("SIM_ACC1_SCAL_X", "0.0"),
            ("SIM_ACC1_SCAL_Y", "0.0"),
            ("SIM_ACC1_SCAL_Z", "0.0"),
        ],
    );
    let _devices = Devices::start(
        &config,
        &root,
        &[
            "--iio-accel-offset",
            "0.1,-0.2,0.3",
            "--iio-accel-scale",
            "1.02,0.98,1.01",
            "--iio-tumble-s",
            "3",
        ],
    );
    let out = calibrate(&["accel", "--timeout", "60"], &config);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{stderr}");
    assert_eq!(stderr.matches(" measured, ").count(), 6, "{stderr}");
    for (key, want, tolerance) in [
        ("CAL_ACC0_XOFF", 0.1, 0.01),
        ("CAL_ACC0_YOFF", -0.2, 0.01),
        ("CAL_ACC0_ZOFF", 0.3, 0.01),
        ("CAL_ACC0_XSCALE", 1.02, 0.002),
        ("CAL_ACC0_YSCALE", 0.98, 0.002),
        ("CAL_ACC0_ZSCALE", 1.01, 0.002),
    ] {
        let got = value_in(&config, key);
        assert!((got - want).abs() < tolerance, "{key} = {got}, want {want}");
    }
}

#[test]
fn calibrate_refuses_a_vehicle_that_moves_and_a_source_that_is_not_a_sensor_and_writes_nothing() {
    let _heavy = heavy();
    let (_, config, root) = iio_config("calmoving", &[]);
    let before = std::fs::read_to_string(&config).unwrap();
    let _devices = Devices::start(&config, &root, &["--iio-tumble-s", "0.7"]);
    let out = calibrate(&["gyro", "--seconds", "5", "--timeout", "30"], &config);
    assert_eq!(out.status.code(), Some(2));
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stderr.contains("gyro calibration refused: the vehicle moved"),
        "{stderr}"
    );
    assert!(stderr.contains("nothing written"), "{stderr}");
    assert_eq!(std::fs::read_to_string(&config).unwrap(), before);
    // The plant is no sensor to calibrate.
    let (_, plain) = unique_config("calplant", &[]);
    let out = calibrate(&["gyro"], &plain);
    assert_eq!(out.status.code(), Some(2));
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stderr.contains("calibration reads a real sensor source"),
        "{stderr}"
    );
}

/// A truth CSV's rows (time, x, y, z) from the first one airborne (z above 5 cm).
fn airborne_rows(path: &std::path::Path) -> Vec<[f64; 4]> {
    let rows = trajectory_rows(path);
    let from = rows
        .iter()
        .position(|r| r[3] < -0.05)
        .unwrap_or_else(|| panic!("{} never took off", path.display()));
    rows[from..]
        .iter()
        .map(|r| [r[0], r[1], r[2], r[3]])
        .collect()
}

/// Flies the paper mission in real time on `simulator` (or the plant over iceoryx2), to
/// completion, and returns its airborne truth.
fn paper_truth(
    tag: &str,
    config: &std::path::Path,
    vehicle: &str,
    simulator: Option<&str>,
) -> Vec<[f64; 4]> {
    let csv = temp_dir(tag).join("truth.csv");
    let mission = repo("config/missions/paper.toml");
    let mut args = vec![
        "--json",
        "--realtime",
        "--mission",
        mission.to_str().unwrap(),
        "--truth-csv",
        csv.to_str().unwrap(),
    ];
    if let Some(s) = simulator {
        args.extend(["--simulator", s]);
    }
    let mut stack = Stack::fly(vehicle, config, &args);
    let out = stack.wait(Duration::from_secs(180));
    assert_eq!(out.code, Some(0), "{tag}: {}\n{}", out.stdout, out.stderr);
    let v = json(&out);
    assert_eq!(v["completed"], true, "{tag}: {v}");
    assert_nothing_left(&stack);
    airborne_rows(&csv)
}

#[test]
fn the_paper_mission_on_the_board_and_iio_stand_ins_flies_within_centimetres_of_the_plant_over_iceoryx2()
 {
    let _heavy = heavy();
    let (vehicle, config) = unique_config("cmpplant", &[]);
    let reference = paper_truth("cmpplant", &config, &vehicle, None);
    let port = free_udp_port();
    let (url, serve) = (
        format!("\"udpout:127.0.0.1:{port}\""),
        format!("\"udpin:127.0.0.1:{port}\""),
    );
    let (vehicle, config) = unique_config(
        "cmpboard",
        &[
            ("profile", "\"companion\""),
            ("[sensors] source", "\"board\""),
            ("[sensors.board] url", &url),
            ("[sensors.board] serve", &serve),
            ("backend", "\"mavlink\""),
        ],
    );
    let board = paper_truth("cmpboard", &config, &vehicle, Some("board"));
    let (vehicle, config, _) = iio_config("cmpiio", &[]);
    let iio = paper_truth("cmpiio", &config, &vehicle, Some("iio"));
    // (source, run, max, rms): the board's GPS_RAW_INT has no vertical speed, so its vertical
    // channel leans on the barometer alone; the iio source's gpsd reports velD (UBX).
    for (name, run, max, rms_max) in [("board", &board, 0.8, 0.4), ("iio", &iio, 0.3, 0.15)] {
        // Step by step from take-off, over the reference's flight.
        let n = reference.len().min(run.len());
        assert!(n > 10_000, "{name}: {n} airborne steps");
        let (mut worst, mut sum) = (0.0f64, 0.0f64);
        for (a, b) in reference.iter().zip(run.iter()).take(n) {
            let d = ((a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2) + (a[3] - b[3]).powi(2)).sqrt();
            worst = worst.max(d);
            sum += d * d;
        }
        let rms = (sum / n as f64).sqrt();
        eprintln!(
            "{name} against the plant over iceoryx2: max {worst:.3} m, rms {rms:.3} m over {n} steps"
        );
        // Measured here: board 0.69 / 0.33 m since the plant's GPS lags and wanders (0.34 /
        // 0.16 before; the board's fixes are stamped on arrival, with no vertical speed),
        // iio within its bounds. Real time: the runs' timing differs by a step or two; the
        // protocols quantise: HIGHRES_IMU not at all, IIO 4.8 mm/s² and 1 mrad/s, UBX 1 mm
        // and 1 cm/s.
        assert!(
            worst < max && rms < rms_max,
            "{name}: max {worst} m, rms {rms} m"
        );
    }
}

#[test]
fn calibrate_gyro_reads_the_boards_imu_stream_when_the_source_is_a_board() {
    let _heavy = heavy();
    let port = free_udp_port();
    let (url, serve) = (
        format!("\"udpout:127.0.0.1:{port}\""),
        format!("udpin:127.0.0.1:{port}"),
    );
    let (_, config) = unique_config(
        "calboard",
        &[
            ("profile", "\"companion\""),
            ("[sensors] source", "\"board\""),
            ("[sensors.board] url", &url),
            ("backend", "\"mavlink\""),
        ],
    );
    require_stack_binaries();
    let plant =
        std::path::Path::new(env!("CARGO_BIN_EXE_rtflight")).with_file_name("rtflight-plant");
    let board = std::process::Command::new(plant)
        .args([
            "--serve-board",
            &serve,
            "--realtime",
            "--duration",
            "60",
            "--config",
        ])
        .arg(&config)
        .stderr(std::process::Stdio::null())
        .spawn()
        .expect("start the board stand-in");
    let _board = Devices(board);
    let out = calibrate(&["gyro", "--seconds", "2", "--timeout", "30"], &config);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    // The stand-in's HIGHRES_IMU gyro is the plant's: what is found is its constant bias
    // (SIM_GYR1_BIAS_*), the noise and the slow bias walk, and it is written.
    for (key, want) in ["CAL_GYRO0_XOFF", "CAL_GYRO0_YOFF", "CAL_GYRO0_ZOFF"]
        .into_iter()
        .zip(plant_gyro_bias())
    {
        let got = value_in(&config, key);
        assert!((got - want).abs() < 0.003, "{key} = {got}, want {want}");
    }
    let text = std::fs::read_to_string(&config).unwrap();
    assert!(text.contains("parameters from calibration"), "{text}");
}

#[test]
fn an_iio_device_that_is_not_there_is_named_with_the_devices_that_are_and_the_run_gives_up() {
    let _heavy = heavy();
    // The devices as the stand-in plays them (mpu9250, ms5611, ak8963) ...
    let (_, config, root) = iio_config("iiomissing", &[]);
    let _devices = Devices::start(&config, &root, &[]);
    // ... and a stack configured for an IMU the machine does not have.
    let wrong = config.with_file_name("wrong.toml");
    let text = std::fs::read_to_string(&config).unwrap();
    std::fs::write(
        &wrong,
        text.replace("imu = \"mpu9250\"", "imu = \"icm42688\""),
    )
    .unwrap();
    let vehicle = text
        .lines()
        .find_map(|l| l.strip_prefix("name = \""))
        .map(|n| n.trim_end_matches('"').to_owned())
        .unwrap();
    let mut stack = Stack::fly(&vehicle, &wrong, &["--realtime", "--duration", "8"]);
    let out = stack.wait(Duration::from_secs(60));
    assert_eq!(out.code, Some(1), "{}", out.stderr);
    assert!(
        out.stderr.contains("no IIO device named \"icm42688\" in")
            && out.stderr.contains("(there: mpu9250, ms5611, ak8963)"),
        "{}",
        out.stderr
    );
    assert!(
        out.stderr.contains("giving up on rtflight-plant"),
        "{}",
        out.stderr
    );
    assert_nothing_left(&stack);
}
