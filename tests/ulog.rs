//! Flight logs read by a reader no one here wrote: `pyulog` (PyPI, in the test venv) opens
//! the ULog `rtflight sim --log` writes, its `ulog_info`, `ulog_params` and `ulog2csv`
//! tools list and convert it, and the values read back are the trajectory file's. Bad logs
//! give `rtflight log` a clear error.

#![allow(
    clippy::panic,
    clippy::unwrap_used,
    clippy::expect_used,
    reason = "a test fails by panicking: an unwrap, expect or panic is its assertion, with the reason in the message"
)]

mod common;

use std::path::{Path, PathBuf};
use std::process::Command;

fn rtflight() -> Command {
    Command::new(env!("CARGO_BIN_EXE_rtflight"))
}

/// Runs `cmd`, asserts it succeeded, and returns its standard output.
fn stdout_of(cmd: &mut Command) -> String {
    let out = cmd.output().unwrap();
    assert!(
        out.status.success(),
        "{cmd:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout).into_owned()
}

fn venv_tool(name: &str) -> PathBuf {
    let py = common::venv_python("pyulog");
    py.with_file_name(name)
}

/// A `sim` flight of the paper mission with its log and trajectory.
fn sim_log(dir: &Path) -> (PathBuf, PathBuf) {
    let (log, csv) = (dir.join("sim.ulg"), dir.join("sim.csv"));
    let config = dir.join("full.toml");
    std::fs::write(&config, "[logger]\nprofile = \"full\"\n").unwrap();
    let stdout = stdout_of(
        rtflight()
            .arg("sim")
            .arg("--config")
            .arg(&config)
            .arg("--mission")
            .arg(common::repo("config/missions/paper.toml"))
            .arg("--log")
            .arg(&log)
            .arg("--truth-csv")
            .arg(&csv),
    );
    assert!(
        stdout.contains(&format!("log: {}", log.display())),
        "{stdout}"
    );
    (log, csv)
}

/// What the Python `script` (pyulog in the venv) prints as JSON for `log`.
fn pyulog_script(script: &str, log: &Path) -> serde_json::Value {
    let out = stdout_of(
        Command::new(common::venv_python("pyulog"))
            .args(["-c", script])
            .arg(log),
    );
    serde_json::from_str(&out).unwrap_or_else(|e| panic!("{e}: {out}"))
}

const PX4_TOPICS: &[&str] = &[
    "sensor_combined",
    "vehicle_gps_position",
    "vehicle_attitude",
    "vehicle_local_position",
    "vehicle_attitude_setpoint",
    "vehicle_angular_velocity",
    "actuator_motors",
    "actuator_outputs",
    "vehicle_status",
    "position_setpoint_triplet",
    "vehicle_local_position_setpoint",
    "vehicle_local_position_groundtruth",
];

#[test]
fn the_default_profile_logs_every_topic_at_px4s_intervals_in_under_5_mb_a_minute_and_replay_refuses_it()
 {
    let dir = common::temp_dir("ulog-profile");
    let (log, csv) = (dir.join("default.ulg"), dir.join("default.csv"));
    // The embedded configuration: its profile is "default".
    let stdout = stdout_of(
        rtflight()
            .args(["sim", "--mission"])
            .arg(common::repo("config/missions/paper.toml"))
            .arg("--log")
            .arg(&log)
            .arg("--truth-csv")
            .arg(&csv),
    );
    assert!(stdout.contains("log: "), "{stdout}");
    let v = pyulog_summary(&log, &dir);
    let flown_s = std::fs::read_to_string(&csv).unwrap().lines().count() as f64 / 800.0;
    let count = |t: &str| v["topics"][t].as_u64().unwrap_or(0) as f64;
    // Every topic is there, at PX4's default rate (±3 %: the first and last samples).
    for (topic, hz) in [
        ("sensor_combined", 200.0),
        ("vehicle_angular_velocity", 50.0),
        ("vehicle_attitude", 20.0),
        ("vehicle_attitude_setpoint", 20.0),
        ("vehicle_torque_setpoint", 50.0),
        ("vehicle_local_position", 10.0),
        ("actuator_motors", 10.0),
        ("actuator_outputs", 10.0),
        ("vehicle_local_position_groundtruth", 50.0),
        ("sensor_gps", 1.0),
    ] {
        let rate = count(topic) / flown_s;
        assert!(
            (rate - hz).abs() <= hz * 0.03 + 1.0 / flown_s,
            "{topic}: {rate:.2} Hz, PX4's default {hz} Hz ({v})"
        );
    }
    for t in PX4_TOPICS {
        assert!(count(t) > 0.0, "{t} missing: {v}");
    }
    let bytes = std::fs::metadata(&log).unwrap().len() as f64;
    let per_minute = bytes / flown_s * 60.0;
    assert!(
        per_minute < 5e6,
        "{:.2} MB per flight minute ({bytes} bytes in {flown_s:.1} s)",
        per_minute * 1e-6
    );
    // What Flight Review reads to name the vehicle, draw the GPS track and group logs.
    let info = pyulog_script(
        r#"
import json, sys
from pyulog import ULog
u = ULog(sys.argv[1])
g = u.get_dataset('vehicle_gps_position')
print(json.dumps({
    'info': {k: u.msg_info_dict[k] for k in ('ver_data_format', 'sys_uuid', 'ver_sw_release', 'rtflight_log_profile')},
    'mav_type': u.initial_parameters['MAV_TYPE'],
    'lat': float(g.data['latitude_deg'][-1]),
    'alt': float(g.data['altitude_msl_m'][-1]),
}))
"#,
        &log,
    );
    assert_eq!(info["info"]["ver_data_format"], 2, "{info}");
    assert_eq!(info["info"]["rtflight_log_profile"], "default", "{info}");
    assert!(
        info["info"]["sys_uuid"]
            .as_str()
            .is_some_and(|u| u.starts_with("rtflight-")),
        "{info}"
    );
    assert_eq!(info["info"]["ver_sw_release"], 0x0001_00FF, "{info}");
    assert_eq!(info["mav_type"], 2, "a quadrotor: {info}");
    assert!(info["lat"].as_f64().unwrap().abs() > 1.0, "{info}");
    // A decimated log cannot be replayed step for step: said so, and nothing written.
    let out_csv = dir.join("replay.csv");
    let out = rtflight()
        .args(["log", "replay"])
        .arg(&log)
        .args(["--law", "attitude", "--out"])
        .arg(&out_csv)
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("profile = \"default\"") && err.contains("profile = \"full\""),
        "{err}"
    );
    assert!(!out_csv.exists());
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn pyulog_reads_a_sim_log_and_its_values_are_the_trajectory() {
    let dir = common::temp_dir("ulog-sim");
    let (log, csv) = sim_log(&dir);

    // The library: every topic, the parameters, the logged messages.
    let script = r#"
import json, sys
from pyulog import ULog
u = ULog(sys.argv[1])
gt = u.get_dataset('vehicle_local_position_groundtruth')
print(json.dumps({
    'topics': {d.name: len(d.data['timestamp']) for d in u.data_list},
    'params': u.initial_parameters,
    'messages': [m.message for m in u.logged_messages],
    'dropouts': len(u.dropouts),
    'gt_t': [int(t) for t in gt.data['timestamp'][::800]],
    # The stored f32 values as their bits: exact, whatever the JSON float printing.
    'gt_z': [int(b) for b in gt.data['z'][::800].view('uint32')],
    'gt_x': [int(b) for b in gt.data['x'][::800].view('uint32')],
}))
"#;
    let v = pyulog_script(script, &log);
    for t in PX4_TOPICS {
        let n = v["topics"][t].as_u64().unwrap_or(0);
        assert!(n > 0, "pyulog found no {t}: {}", v["topics"]);
    }
    assert_eq!(v["dropouts"], 0);
    assert!(
        v["params"]["MPC_XY_VEL_MAX"].as_f64().is_some(),
        "{}",
        v["params"]
    );
    assert!(
        v["params"]["MAV_SYS_ID"].as_i64().is_some(),
        "{}",
        v["params"]
    );
    let messages: Vec<&str> = v["messages"]
        .as_array()
        .unwrap()
        .iter()
        .filter_map(|m| m.as_str())
        .collect();
    assert!(messages.contains(&"Armed"), "{messages:?}");
    assert!(messages.contains(&"Flight mode: mission"), "{messages:?}");
    assert!(messages.contains(&"Mission finished"), "{messages:?}");

    // Values read back equal the trajectory file's (the log stores f32).
    let rows = common::trajectory_rows(&csv);
    let times = v["gt_t"].as_array().unwrap();
    assert!(times.len() > 10);
    for (i, t) in times.iter().enumerate() {
        let t_us = t.as_u64().unwrap();
        let row = rows
            .iter()
            .find(|r| (r[0] * 1e6).round() as u64 == t_us)
            .unwrap_or_else(|| panic!("no trajectory row at {t_us} µs"));
        let bits = |key: &str| v[key][i].as_u64().unwrap() as u32;
        assert_eq!(bits("gt_x"), (row[1] as f32).to_bits(), "x at {t_us} µs");
        assert_eq!(bits("gt_z"), (row[3] as f32).to_bits(), "z at {t_us} µs");
    }

    // The command-line tools.
    let info = stdout_of(Command::new(venv_tool("ulog_info")).arg(&log));
    for t in PX4_TOPICS {
        assert!(info.contains(t), "ulog_info does not list {t}:\n{info}");
    }
    let params = stdout_of(Command::new(venv_tool("ulog_params")).arg(&log));
    assert!(
        params.lines().any(|l| l.starts_with("MPC_XY_VEL_MAX")),
        "ulog_params:\n{params}"
    );
    let csv_dir = dir.join("csv");
    std::fs::create_dir_all(&csv_dir).unwrap();
    stdout_of(
        Command::new(venv_tool("ulog2csv"))
            .arg(&log)
            .arg("-o")
            .arg(&csv_dir),
    );
    let files: Vec<String> = std::fs::read_dir(&csv_dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    for t in rtflight_topic_names() {
        assert!(
            files.iter().any(|f| f.ends_with(&format!("_{t}_0.csv"))),
            "ulog2csv wrote no {t}: {files:?}"
        );
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// The topics a lockstep or `sim` log holds data of: every one but the host's load
/// (`cpuload`), which is measured in real time only.
fn rtflight_topic_names() -> Vec<&'static str> {
    rtflight_ulog::topics::Topic::ALL
        .iter()
        .filter(|t| **t != rtflight_ulog::topics::Topic::Cpuload)
        .map(|t| t.name())
        .collect()
}

#[test]
fn log_info_and_plot_read_a_log_and_bad_logs_are_clear_errors() {
    let dir = common::temp_dir("ulog-info");
    let (log, _) = sim_log(&dir);
    let text = stdout_of(rtflight().args(["log", "info"]).arg(&log));
    assert!(text.starts_with("rtflight log: "), "{text}");
    let imu = text
        .lines()
        .find(|l| l.starts_with("sensor_combined "))
        .unwrap_or_else(|| panic!("{text}"));
    let rate: f64 = imu.split_whitespace().last().unwrap().parse().unwrap();
    assert!((rate - 800.0).abs() < 1.0, "IMU at {rate} Hz: {imu}");
    assert!(text.contains("dropouts: 0"), "{text}");
    assert!(text.contains("INFO Armed"), "{text}");

    // The plots a tuner looks at first, each with its lines named.
    let plots = dir.join("plots");
    let listed = stdout_of(
        rtflight()
            .args(["log", "plot"])
            .arg(&log)
            .arg("--out")
            .arg(&plots),
    );
    for (file, labels) in [
        (
            "position.svg",
            &["x setpoint", "z setpoint", "x trajectory"][..],
        ),
        ("attitude.svg", &["roll setpoint", "yaw"][..]),
        ("rates.svg", &["x rate", "z rate"][..]),
        ("motors.svg", &["motor 0", "motor 3"][..]),
        (
            "timing.svg",
            &["sensor_combined", "vehicle_angular_velocity"][..],
        ),
    ] {
        let path = plots.join(file);
        assert!(listed.contains(&path.display().to_string()), "{listed}");
        let svg = std::fs::read_to_string(&path).unwrap();
        assert!(svg.starts_with("<svg"), "{file}");
        for label in labels {
            assert!(svg.contains(label), "{file} has no line {label:?}");
        }
        // A line of thousands of points, not an empty frame.
        assert!(svg.len() > 50_000, "{file}: {} bytes", svg.len());
    }
    assert!(
        !std::fs::read_to_string(plots.join("motors.svg"))
            .unwrap()
            .contains("motor 4")
    );

    let bytes = std::fs::read(&log).unwrap();
    let cases: [(&str, Vec<u8>, &str); 3] = [
        (
            "garbage.ulg",
            b"not a log at all".to_vec(),
            "not a ULog file",
        ),
        ("header.ulg", bytes[..10].to_vec(), "inside its file header"),
        (
            "definitions.ulg",
            bytes[..200].to_vec(),
            "inside its definitions section",
        ),
    ];
    for (name, content, expected) in cases {
        let path = dir.join(name);
        std::fs::write(&path, &content).unwrap();
        let out = rtflight()
            .args(["log", "info"])
            .arg(&path)
            .output()
            .unwrap();
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{name}: {stderr}");
        assert!(stderr.contains(expected), "{name}: {stderr}");
        assert!(
            stderr.contains(name),
            "{name}: the error names the file: {stderr}"
        );
        assert!(!stderr.contains("panicked"), "{stderr}");
        assert_eq!(
            std::fs::read(&path).unwrap(),
            content,
            "the file is untouched"
        );
        // Plotting it fails the same way and writes nothing.
        let out_dir = dir.join(format!("plots-{name}"));
        let out = rtflight()
            .args(["log", "plot"])
            .arg(&path)
            .arg("--out")
            .arg(&out_dir)
            .output()
            .unwrap();
        assert_eq!(out.status.code(), Some(2));
        assert!(String::from_utf8_lossy(&out.stderr).contains(expected));
        assert!(!out_dir.exists(), "{name}: nothing written");
    }
    // Cut inside the data (a killed writer): read up to the cut, and said so.
    let path = dir.join("cut.ulg");
    std::fs::write(&path, &bytes[..bytes.len() - 3]).unwrap();
    let text = stdout_of(rtflight().args(["log", "info"]).arg(&path));
    assert!(text.contains("cut short"), "{text}");
    // A missing file.
    let out = rtflight()
        .args(["log", "info"])
        .arg(dir.join("missing.ulg"))
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("cannot read"));
    let _ = std::fs::remove_dir_all(&dir);
}

/// A `sim` log of the paper mission flown with the default configuration changed by
/// `replace`; its directory and path.
fn paper_sim_log(tag: &str, replace: &[(&str, &str)]) -> (PathBuf, PathBuf) {
    paper_sim_log_of(&common::unique_config(tag, replace).1)
}

/// A `sim` log of the paper mission flown with `config`, beside it; its directory and path.
fn paper_sim_log_of(config: &Path) -> (PathBuf, PathBuf) {
    let dir = config.parent().unwrap().to_path_buf();
    let log = dir.join("flight.ulg");
    stdout_of(
        rtflight()
            .args(["sim", "--config"])
            .arg(config)
            .arg("--mission")
            .arg(common::repo("config/missions/paper.toml"))
            .arg("--log")
            .arg(&log),
    );
    (dir, log)
}

#[test]
fn an_ekf_log_carries_the_estimators_report_under_px4_names() {
    let (dir, log) = paper_sim_log("ulog-ekf", &[("[estimator] filter", "\"ekf\"")]);
    let script = r#"
import json, sys
import numpy as np
from pyulog import ULog
u = ULog(sys.argv[1])
def last(topic, field):
    return float(u.get_dataset(topic).data[field][-1])
status = u.get_dataset('estimator_status').data
ratios = u.get_dataset('estimator_innovation_test_ratios').data
lp = u.get_dataset('vehicle_local_position').data
print(json.dumps({
    'n': {t: len(u.get_dataset(t).data['timestamp']) for t in
          ['estimator_status', 'estimator_innovations', 'estimator_innovation_test_ratios',
           'estimator_states', 'vehicle_local_position']},
    'pos_test_ratio_p95': float(np.nanpercentile(status['pos_test_ratio'], 95)),
    'mag_test_ratio_p95': float(np.nanpercentile(status['mag_test_ratio'], 95)),
    'gps_hpos_ratio_p95': float(np.nanpercentile(ratios['gps_hpos[0]'], 95)),
    'flags': int(status['control_mode_flags'][-1]),
    'flags_any': int(np.bitwise_or.reduce(status['control_mode_flags'].astype(np.uint64))),
    'gyro_bias': [last('estimator_states', 'states[%d]' % i) for i in (10, 11, 12)],
    'n_states': int(u.get_dataset('estimator_states').data['n_states'][-1]),
    'innovation_n': last('estimator_innovations', 'gps_hpos[0]'),
    'heading_resets': int(lp['heading_reset_counter'][-1]),
    'xy_resets': int(lp['xy_reset_counter'][-1]),
}))
"#;
    let v = pyulog_script(script, &log);
    // One report per local position (100 Hz), in every topic.
    let n = &v["n"];
    let local = n["vehicle_local_position"].as_u64().unwrap();
    assert!(local > 1000, "{n}");
    for t in [
        "estimator_status",
        "estimator_innovations",
        "estimator_innovation_test_ratios",
        "estimator_states",
    ] {
        assert_eq!(n[t].as_u64(), Some(local), "{t}: {n}");
    }
    // A healthy flight: the gates are far from refusing.
    for k in [
        "pos_test_ratio_p95",
        "mag_test_ratio_p95",
        "gps_hpos_ratio_p95",
    ] {
        let r = v[k].as_f64().unwrap();
        assert!(r > 0.0 && r < 1.0, "{k} = {r}");
    }
    // tilt and yaw aligned, GPS, 3-axis magnetometer (the paper's mission ends in the
    // air), baro and GPS height.
    let flags = v["flags"].as_u64().unwrap();
    for bit in [0, 1, 2, 5, 9, 11] {
        assert!(
            flags & (1 << bit) != 0,
            "flag bit {bit} not set: {flags:#x}"
        );
    }
    assert_eq!(
        flags & (1 << 4),
        0,
        "no heading fusion in the air: {flags:#x}"
    );
    // On the ground before take-off the magnetometer gave a heading (EKF2_MAG_TYPE
    // automatic).
    let any = v["flags_any"].as_u64().unwrap();
    assert!(any & (1 << 4) != 0, "heading on the ground: {any:#x}");
    // The plant's gyro bias (SIM_GYR1_BIAS_*: 0.003, -0.002, 0.004 rad/s, plus its walk).
    let bias: Vec<f64> = v["gyro_bias"]
        .as_array()
        .unwrap()
        .iter()
        .map(|b| b.as_f64().unwrap())
        .collect();
    for (b, truth) in bias.iter().zip([0.003, -0.002, 0.004]) {
        assert!((b - truth).abs() < 0.0015, "gyro bias {bias:?}");
    }
    assert_eq!(v["n_states"], 22);
    assert!(v["innovation_n"].as_f64().is_some_and(f64::is_finite));
    // The heading alignment and the first GPS fix (position and velocity set to it).
    assert_eq!(v["heading_resets"], 1);
    assert_eq!(v["xy_resets"], 1);
    let _ = std::fs::remove_dir_all(&dir);
}

/// The IMU vote in the log under PX4's `sensors_status_imu`: three gyros and three
/// accelerometers, the first flown on; the first gyro stuck from 20 s for 3 s is marked
/// unhealthy and the second becomes the primary, and stays so once the first is healthy again.
#[test]
fn a_log_carries_the_imu_vote_as_sensors_status_imu() {
    let (_, config) = common::config_with(
        "ulog-imu",
        "\n[[faults.sensor]]\nsensor = \"gyro\"\ninstance = 1\nfailure = \"stuck\"\nstart = 20.0\nduration = 3.0\n",
    );
    let (dir, log) = paper_sim_log_of(&config);
    let script = r#"
import json, sys
from pyulog import ULog
u = ULog(sys.argv[1])
d = u.get_dataset('sensors_status_imu').data
t = d['timestamp'] * 1e-6
def at(field, when):
    i = next(k for k in range(len(t)) if t[k] >= when)
    return int(d[field][i])
print(json.dumps({
    'n': len(t),
    'n_local': len(u.get_dataset('vehicle_local_position').data['timestamp']),
    'ids': [int(d['gyro_device_ids[%d]' % i][0]) for i in range(4)],
    'priority': [int(d['gyro_priority[%d]' % i][0]) for i in range(4)],
    'primary_before': at('gyro_device_id_primary', 19.0),
    'primary_after': at('gyro_device_id_primary', 30.0),
    'primary_end': int(d['gyro_device_id_primary'][-1]),
    'healthy_before': [at('gyro_healthy[%d]' % i, 19.0) for i in range(3)],
    'gyro0_unhealthy_in_fault': any(not d['gyro_healthy[0]'][k] for k in range(len(t)) if 20.0 <= t[k] <= 23.0),
    'healthy_end': [int(d['gyro_healthy[%d]' % i][-1]) for i in range(3)],
    'accel_primary': sorted(set(int(x) for x in d['accel_device_id_primary'])),
    'inconsistency_before': max(float(d['gyro_inconsistency_rad_s[%d]' % i][k]) for i in range(3) for k in range(len(t)) if 10.0 <= t[k] <= 19.0),
}))
"#;
    let v = pyulog_script(script, &log);
    assert_eq!(v["n"], v["n_local"], "one per local position: {v}");
    assert_eq!(v["ids"], serde_json::json!([1, 2, 3, 0]), "{v}");
    assert_eq!(v["priority"], serde_json::json!([50, 50, 50, 0]), "{v}");
    assert_eq!(v["primary_before"], 1, "{v}");
    assert_eq!(v["healthy_before"], serde_json::json!([1, 1, 1]), "{v}");
    assert_eq!(v["gyro0_unhealthy_in_fault"], true, "{v}");
    assert_eq!(v["primary_after"], 2, "{v}");
    assert_eq!(v["primary_end"], 2, "no switch back: {v}");
    assert_eq!(v["healthy_end"], serde_json::json!([1, 1, 1]), "{v}");
    assert_eq!(v["accel_primary"], serde_json::json!([1]), "{v}");
    assert!(v["inconsistency_before"].as_f64().unwrap() < 0.05, "{v}");
    let _ = std::fs::remove_dir_all(&dir);
}

fn replay(log: &Path, law: &str, args: &[&str], out: &Path) -> String {
    stdout_of(
        rtflight()
            .args(["log", "replay"])
            .arg(log)
            .args(["--law", law, "--out"])
            .arg(out)
            .args(args),
    )
}

#[test]
fn replaying_the_attitude_law_reproduces_the_log_bit_for_bit_and_a_changed_gain_moves_it() {
    // The flight ran with a roll-rate gain other than the default: replay must take the
    // log's parameters, not the embedded configuration's.
    let (dir, log) = paper_sim_log("ulog-replay", &[("MC_ROLLRATE_P", "0.17")]);
    let same = dir.join("same.csv");
    let text = replay(&log, "attitude", &[], &same);
    assert!(text.contains(" 0 differ from the log"), "{text}");
    let rows = common::trajectory_rows(&same);
    assert!(rows.len() > 20_000, "{} steps", rows.len());
    for r in &rows {
        // Logged and replayed columns side by side: bit-equal.
        for c in 0..3 {
            assert_eq!(
                r[1 + c].to_bits(),
                r[4 + c].to_bits(),
                "torque at {} s",
                r[0]
            );
            assert_eq!(
                r[7 + c].to_bits(),
                r[10 + c].to_bits(),
                "thrust at {} s",
                r[0]
            );
        }
    }

    let changed = dir.join("changed.csv");
    let text = replay(
        &log,
        "attitude",
        &["--param", "MC_ROLLRATE_P=0.3"],
        &changed,
    );
    assert!(!text.contains(" 0 differ"), "{text}");
    let rows = common::trajectory_rows(&changed);
    let roll_moved = rows.iter().any(|r| (r[1] - r[4]).abs() > 1e-3);
    assert!(
        roll_moved,
        "a doubled roll-rate gain left the roll torque alone"
    );
    // The pitch axis has its own gain, and the replayed inputs are the log's: unchanged.
    assert!(
        rows.iter().all(|r| r[2].to_bits() == r[5].to_bits()),
        "pitch torque moved"
    );

    // Bad parameters are refused with the reason, and nothing is written.
    for (arg, expected) in [
        ("NOPE=1", "unknown parameter NOPE"),
        ("MC_ROLLRATE_P", "expected NAME=VALUE"),
        ("MC_ROLLRATE_P=fast", "is not a number"),
    ] {
        let out_path = dir.join("bad.csv");
        let out = rtflight()
            .args(["log", "replay"])
            .arg(&log)
            .args(["--law", "attitude", "--param", arg, "--out"])
            .arg(&out_path)
            .output()
            .unwrap();
        assert_eq!(out.status.code(), Some(2));
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert!(stderr.contains(expected), "{arg}: {stderr}");
        assert!(!out_path.exists(), "{arg}: nothing written");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// pyulog's view of `log`: samples per topic, logged messages, dropouts, and whether its
/// `ulog2csv` converts every topic.
fn pyulog_summary(log: &Path, dir: &Path) -> serde_json::Value {
    let script = r#"
import json, sys
from pyulog import ULog
u = ULog(sys.argv[1])
print(json.dumps({
    'topics': {d.name: len(d.data['timestamp']) for d in u.data_list},
    'messages': [m.message for m in u.logged_messages],
    'dropouts': len(u.dropouts),
    'params': len(u.initial_parameters),
}))
"#;
    let out = stdout_of(
        Command::new(common::venv_python("pyulog"))
            .args(["-c", script])
            .arg(log),
    );
    let csv_dir = dir.join("csv");
    std::fs::create_dir_all(&csv_dir).unwrap();
    stdout_of(
        Command::new(venv_tool("ulog2csv"))
            .arg("-o")
            .arg(&csv_dir)
            .arg(log),
    );
    let csvs = std::fs::read_dir(&csv_dir).unwrap().count();
    let mut v: serde_json::Value = serde_json::from_str(&out).unwrap();
    v["csv_files"] = csvs.into();
    v
}

fn fly_json(stdout: &str) -> serde_json::Value {
    let line = stdout
        .lines()
        .rfind(|l| l.starts_with('{'))
        .unwrap_or_else(|| panic!("no JSON in {stdout}"));
    serde_json::from_str(line).unwrap()
}

/// `rtflight fly` of the paper mission in lockstep writing `log`; it must succeed. The stack
/// (whose files go when it is dropped) and its end.
fn fly_paper_logged(vehicle: &str, config: &Path, log: &Path) -> (common::Stack, common::Finished) {
    let mission = common::repo("config/missions/paper.toml");
    let mut stack = common::Stack::fly(
        vehicle,
        config,
        &[
            "--mission",
            mission.to_str().unwrap(),
            "--log",
            log.to_str().unwrap(),
            "--json",
        ],
    );
    let done = stack.wait(std::time::Duration::from_secs(180));
    assert_eq!(done.code, Some(0), "{}\n{}", done.stdout, done.stderr);
    (stack, done)
}

#[test]
fn a_lockstep_fly_log_is_the_sim_log_byte_for_byte() {
    let dir = common::temp_dir("ulog-fly");
    let (vehicle, config) = common::unique_config("ulogfly", &[]);
    let mission = common::repo("config/missions/paper.toml");
    let fly_log = dir.join("fly.ulg");
    let (_stack, done) = fly_paper_logged(&vehicle, &config, &fly_log);
    let sim_log = dir.join("sim.ulg");
    stdout_of(
        rtflight()
            .arg("sim")
            .arg("--config")
            .arg(&config)
            .arg("--mission")
            .arg(&mission)
            .arg("--log")
            .arg(&sim_log),
    );
    let (a, b) = (
        std::fs::read(&fly_log).unwrap(),
        std::fs::read(&sim_log).unwrap(),
    );
    let first_difference = a.iter().zip(&b).position(|(x, y)| x != y);
    assert!(
        a.len() == b.len() && first_difference.is_none(),
        "fly log {} bytes, sim log {} bytes, first difference at {first_difference:?}",
        a.len(),
        b.len()
    );
    // The launcher's account of it.
    let v = fly_json(&done.stdout);
    let log = &v["log"];
    assert_eq!(log["path"], fly_log.display().to_string(), "{log}");
    assert_eq!(log["file_bytes"], a.len() as u64, "{log}");
    assert_eq!(log["complete"], true, "{log}");
    assert_eq!(log["dropped_bytes"], 0, "{log}");
    assert_eq!(log["samples_lost"], 0, "{log}");
    assert!(log["cpu_time_s"].as_f64().unwrap() > 0.0, "{log}");
    // And pyulog's.
    let p = pyulog_summary(&fly_log, &dir);
    for t in PX4_TOPICS {
        assert!(p["topics"][t].as_u64().unwrap_or(0) > 0, "no {t}: {p}");
    }
    assert_eq!(p["csv_files"], rtflight_topic_names().len(), "{p}");
    // Both loops replay the lockstep flight's log exactly.
    for law in ["attitude", "position"] {
        let text = replay(&fly_log, law, &[], &dir.join(format!("{law}.csv")));
        assert!(text.contains(" 0 differ from the log"), "{law}: {text}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn replaying_the_position_law_reproduces_the_log_bit_for_bit_and_a_changed_gain_moves_it() {
    // Flown with a position gain other than the default: the replay takes the log's.
    let (dir, log) = paper_sim_log("ulog-replay-pos", &[("MPC_XY_P", "0.8")]);
    let same = dir.join("same.csv");
    let text = replay(&log, "position", &[], &same);
    assert!(text.contains(" 0 differ from the log"), "{text}");
    let rows = common::trajectory_rows(&same);
    // 100 Hz over the 29 s flight.
    assert!(rows.len() > 2_500, "{} steps", rows.len());
    for r in &rows {
        for c in 0..4 {
            assert_eq!(r[1 + c].to_bits(), r[5 + c].to_bits(), "q at {} s", r[0]);
        }
        for c in 0..3 {
            assert_eq!(
                r[9 + c].to_bits(),
                r[12 + c].to_bits(),
                "thrust at {} s",
                r[0]
            );
        }
    }
    let changed = dir.join("changed.csv");
    let text = replay(&log, "position", &["--param", "MPC_XY_P=1.6"], &changed);
    assert!(!text.contains(" 0 differ"), "{text}");
    let rows = common::trajectory_rows(&changed);
    // The body thrust stays on the body z axis; the tilt (the quaternion) is what moves.
    assert!(
        rows.iter()
            .any(|r| (1..5).any(|c| (r[c] - r[c + 4]).abs() > 1e-3)),
        "a doubled position gain left the attitude setpoint alone"
    );
    // An attitude-law gain is not the position law's: bit-equal.
    let text = replay(
        &log,
        "position",
        &["--param", "MC_ROLLRATE_P=0.3"],
        &changed,
    );
    assert!(text.contains(" 0 differ from the log"), "{text}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_realtime_fly_log_opens_in_pyulog_with_every_topic_at_its_rate() {
    let dir = common::temp_dir("ulog-rt");
    let (vehicle, config) = common::unique_config("ulogrt", &[]);
    let log = dir.join("rt.ulg");
    let mut stack = common::Stack::fly(
        &vehicle,
        &config,
        &[
            "--realtime",
            "--duration",
            "18",
            "--log",
            log.to_str().unwrap(),
            "--json",
        ],
    );
    let done = stack.wait(std::time::Duration::from_secs(120));
    assert_eq!(done.code, Some(0), "{}\n{}", done.stdout, done.stderr);
    let v = fly_json(&done.stdout);
    assert_eq!(v["log"]["path"], log.display().to_string(), "{}", v["log"]);
    let p = pyulog_summary(&log, &dir);
    // Every topic, the host's load included: 2 Hz, PX4's load_mon's rate.
    assert_eq!(p["csv_files"], rtflight_topic_names().len() + 1, "{p}");
    let cpuload = p["topics"]["cpuload"].as_u64().unwrap_or(0);
    assert!(
        (30..=50).contains(&cpuload),
        "{cpuload} cpuload samples in 18 s and the start-up: {p}"
    );
    // The loop's 800 Hz topics over 18 s (the vehicle arms after 15, once the EKF fuses GPS,
    // EKF2_REQ_GPS_H after the fix): every sample but those
    // the logger reports lost, and those of periods the real-time plant woke too late for
    // (it skips them, as an IMU would, and counts them as missed deadlines). On a loaded
    // machine the plant may miss many; each one must be accounted for.
    let lost = v["log"]["samples_lost"].as_u64().unwrap();
    let missed = v["latency"]["processes"]["plant"]["missed_deadlines"]
        .as_u64()
        .unwrap_or_else(|| panic!("no plant telemetry: {}", v["latency"]));
    let imu = p["topics"]["sensor_combined"].as_u64().unwrap();
    assert!(
        imu + lost + missed >= 14300 && imu <= 14402,
        "{imu} IMU samples, {lost} lost, {missed} periods the plant skipped: {p}"
    );
    let truth = p["topics"]["vehicle_local_position_groundtruth"]
        .as_u64()
        .unwrap();
    assert_eq!(imu, truth, "the plant publishes both at every step: {p}");
    let messages: Vec<&str> = p["messages"]
        .as_array()
        .unwrap()
        .iter()
        .filter_map(|m| m.as_str())
        .collect();
    assert!(messages.contains(&"Armed"), "{messages:?}");
    assert!(messages.contains(&"Flight mode: mission"), "{messages:?}");
    let info = stdout_of(rtflight().args(["log", "info"]).arg(&log));
    let rate: f64 = info
        .lines()
        .find(|l| l.starts_with("actuator_motors "))
        .and_then(|l| l.split_whitespace().last())
        .and_then(|r| r.parse().ok())
        .unwrap_or_else(|| panic!("{info}"));
    assert!((rate - 800.0).abs() < 40.0, "motors at {rate} Hz: {info}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn killing_the_logger_mid_flight_costs_the_log_and_nothing_else() {
    let dir = common::temp_dir("ulog-kill");
    let (vehicle, config) = common::unique_config("ulogkill", &[]);
    let log = dir.join("killed.ulg");
    let trajectory = dir.join("fly.csv");
    let mut stack = common::Stack::fly(
        &vehicle,
        &config,
        &[
            "--log",
            log.to_str().unwrap(),
            "--truth-csv",
            trajectory.to_str().unwrap(),
            "--json",
        ],
    );
    // Kill it once it has written some of the flight.
    let deadline = std::time::Instant::now() + std::time::Duration::from_secs(60);
    while std::fs::metadata(&log).map_or(0, |m| m.len()) < 2_000_000 {
        assert!(std::time::Instant::now() < deadline, "the log did not grow");
        std::thread::sleep(std::time::Duration::from_millis(5));
    }
    let logger = stack
        .children()
        .into_iter()
        .find(|(_, cmd)| cmd.contains("rtflight-logger"))
        .map(|(pid, _)| pid)
        .expect("the logger runs");
    // SAFETY: kill(2) on this test's own logger process.
    assert_eq!(unsafe { libc::kill(logger, libc::SIGKILL) }, 0);
    let done = stack.wait(std::time::Duration::from_secs(180));
    assert_eq!(done.code, Some(0), "{}\n{}", done.stdout, done.stderr);
    assert!(
        done.stderr.contains("rtflight-logger") && done.stderr.contains("its log ends there"),
        "{}",
        done.stderr
    );
    let v = fly_json(&done.stdout);
    assert_eq!(v["completed"], true, "{v}");
    assert_eq!(v["log"]["died_in_flight"], true, "{}", v["log"]);
    assert_eq!(v["log"]["complete"], false, "{}", v["log"]);
    assert_eq!(v["restarts"]["plant"], 0, "{}", v["restarts"]);
    // Nothing else changed: the flight is the one `sim` flies, step for step.
    let sim = dir.join("sim.csv");
    stdout_of(
        rtflight()
            .arg("sim")
            .arg("--config")
            .arg(&config)
            .arg("--truth-csv")
            .arg(&sim),
    );
    assert!(
        std::fs::read(&trajectory).unwrap() == std::fs::read(&sim).unwrap(),
        "the flight without its logger differs from sim"
    );
    // The log up to the kill opens in pyulog and in `rtflight log info`.
    let p = pyulog_summary(&log, &dir);
    let imu = p["topics"]["sensor_combined"].as_u64().unwrap();
    assert!(imu > 1000 && imu < 48_000, "{imu} IMU samples: {p}");
    let info = stdout_of(rtflight().args(["log", "info"]).arg(&log));
    assert!(info.contains("sensor_combined"), "{info}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn fly_names_its_log_in_the_configured_directory_and_no_log_writes_none() {
    let dir = common::temp_dir("ulog-default");
    let logs = dir.join("logs");
    let dir_value = format!("{:?}", logs.display().to_string());
    let (vehicle, config) = common::unique_config(
        "ulogdefault",
        &[("log_flights", "true"), ("dir", &dir_value)],
    );
    let mission = common::repo("config/missions/paper.toml");
    let mission = mission.to_str().unwrap();
    let mut stack = common::Stack::fly(&vehicle, &config, &["--mission", mission]);
    let done = stack.wait(std::time::Duration::from_secs(180));
    assert_eq!(done.code, Some(0), "{}\n{}", done.stdout, done.stderr);
    let written: Vec<PathBuf> = std::fs::read_dir(&logs)
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    assert_eq!(written.len(), 1, "{written:?}");
    let name = written[0]
        .file_name()
        .unwrap()
        .to_string_lossy()
        .into_owned();
    assert!(name.ends_with("_paper.ulg"), "{name}");
    assert!(
        done.stdout
            .contains(&format!("log: {}", written[0].display())),
        "{}",
        done.stdout
    );
    std::fs::remove_file(&written[0]).unwrap();
    let mut stack = common::Stack::fly(&vehicle, &config, &["--mission", mission, "--no-log"]);
    let done = stack.wait(std::time::Duration::from_secs(180));
    assert_eq!(done.code, Some(0), "{}\n{}", done.stdout, done.stderr);
    assert_eq!(std::fs::read_dir(&logs).unwrap().count(), 0);
    assert!(!done.stdout.contains("log: "), "{}", done.stdout);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn fly_keeps_at_most_max_logs_and_logs_nothing_below_the_free_space_floor() {
    let dir = common::temp_dir("ulog-retention");
    let logs = dir.join("logs");
    std::fs::create_dir_all(&logs).unwrap();
    let dir_value = format!("{:?}", logs.display().to_string());
    let old = [
        "2020-01-01_10-00-00_paper.ulg",
        "2020-01-02_10-00-00_paper.ulg",
    ];
    for name in old.iter().chain(&["mine.ulg"]) {
        std::fs::write(logs.join(name), b"ULog").unwrap();
    }
    let names = || {
        let mut n: Vec<String> = std::fs::read_dir(&logs)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        n.sort();
        n
    };
    let mission = common::repo("config/missions/paper.toml");
    let mission = mission.to_str().unwrap();
    // Two logs at most, the new one included: the oldest goes, what fly did not name stays.
    let (vehicle, config) = common::unique_config(
        "ulogretain",
        &[
            ("log_flights", "true"),
            ("dir", &dir_value),
            ("max_logs", "2"),
        ],
    );
    let mut stack = common::Stack::fly(&vehicle, &config, &["--mission", mission, "--json"]);
    let done = stack.wait(std::time::Duration::from_secs(180));
    assert_eq!(done.code, Some(0), "{}\n{}", done.stdout, done.stderr);
    assert!(
        done.stderr.contains(&format!(
            "deleted the old log {}",
            logs.join(old[0]).display()
        )),
        "{}",
        done.stderr
    );
    let after = names();
    assert_eq!(after.len(), 3, "{after:?}");
    assert_eq!(&after[0], old[1]);
    assert!(
        after[1].ends_with("_paper.ulg") && after[1] != old[1],
        "{after:?}"
    );
    assert_eq!(after[2], "mine.ulg");
    let written = logs.join(&after[1]);
    assert!(std::fs::metadata(&written).unwrap().len() > 1_000_000);
    assert_eq!(fly_json(&done.stdout)["log"]["storage_full"], false);
    drop(stack);

    // A floor above the disk's free space: the flight flies, the log is refused with a
    // warning and leaves no file, and nothing else in the directory is touched.
    let (vehicle, config) = common::unique_config(
        "ulogfloor",
        &[
            ("log_flights", "true"),
            ("dir", &dir_value),
            ("min_free_mb", "16777216"),
        ],
    );
    let mut stack = common::Stack::fly(&vehicle, &config, &["--mission", mission, "--json"]);
    let done = stack.wait(std::time::Duration::from_secs(180));
    assert_eq!(done.code, Some(0), "{}\n{}", done.stdout, done.stderr);
    let v = fly_json(&done.stdout);
    assert_eq!(v["completed"], true, "{v}");
    let log = &v["log"];
    assert_eq!(log["storage_full"], true, "{log}");
    assert_eq!(log["file_bytes"], 0, "{log}");
    assert_eq!(log["complete"], false, "{log}");
    assert_eq!(log["write_failed"], false, "{log}");
    assert!(
        done.stderr
            .contains("the floor is 16777216 MiB ([logger] min_free_mb): logging stopped"),
        "{}",
        done.stderr
    );
    assert_eq!(names(), after);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_log_fly_cannot_write_is_refused_before_anything_starts() {
    let (vehicle, config) = common::unique_config("ulogbad", &[]);
    let mut stack = common::Stack::fly(
        &vehicle,
        &config,
        &["--log", "/proc/rtflight-no-such-dir/x.ulg"],
    );
    let done = stack.wait(std::time::Duration::from_secs(60));
    assert_eq!(done.code, Some(2), "{}\n{}", done.stdout, done.stderr);
    assert!(
        done.stderr.contains("/proc/rtflight-no-such-dir") && done.stderr.contains("for the log"),
        "{}",
        done.stderr
    );
    assert!(
        common::processes_with(&config.display().to_string())
            .iter()
            .all(|(_, cmd)| !cmd.contains("rtflight-"))
    );
}

#[test]
fn in_real_time_a_slow_disk_drops_log_data_counted_and_the_flight_goes_on() {
    use std::io::Read;
    let dir = common::temp_dir("ulog-slow");
    // The smallest write buffer, and a "disk" that takes 4 KiB every 20 ms (200 KB/s, half
    // of what the stack logs in real time): a FIFO read slowly.
    let (vehicle, config) = common::unique_config("ulogslow", &[("buffer_kib", "64")]);
    let fifo = dir.join("slow.ulg");
    let c_path = std::ffi::CString::new(fifo.to_str().unwrap()).unwrap();
    // SAFETY: a valid NUL-terminated path.
    assert_eq!(unsafe { libc::mkfifo(c_path.as_ptr(), 0o600) }, 0);
    let reader = {
        let fifo = fifo.clone();
        std::thread::spawn(move || {
            let mut received = Vec::new();
            // The launcher opens the file once to check it, then the logger writes it.
            while received.is_empty() {
                let mut f = std::fs::File::open(&fifo).unwrap();
                let mut chunk = [0u8; 4096];
                loop {
                    match f.read(&mut chunk) {
                        Ok(0) | Err(_) => break,
                        Ok(n) => received.extend_from_slice(&chunk[..n]),
                    }
                    std::thread::sleep(std::time::Duration::from_millis(20));
                }
            }
            received
        })
    };
    let mut stack = common::Stack::fly(
        &vehicle,
        &config,
        &[
            "--realtime",
            "--duration",
            "17",
            "--log",
            fifo.to_str().unwrap(),
            "--json",
        ],
    );
    let done = stack.wait(std::time::Duration::from_secs(180));
    assert_eq!(done.code, Some(0), "{}\n{}", done.stdout, done.stderr);
    let v = fly_json(&done.stdout);
    assert_eq!(v["duration_reached"], true, "{v}");
    let log = &v["log"];
    assert!(log["dropped_bytes"].as_u64().unwrap() > 0, "{log}");
    assert!(log["dropouts"].as_u64().unwrap() > 0, "{log}");
    assert_eq!(log["complete"], false, "{log}");
    // Slow is not failed: everything queued was written, and the logger ended cleanly.
    assert_eq!(log["write_failed"], false, "{log}");
    assert_eq!(log["exit"], "exited with status 0", "{log}");
    assert!(
        done.stdout.contains("dropped") && done.stdout.contains("dropouts"),
        "{}",
        done.stdout
    );
    // What reached the disk is a log with its gaps marked.
    let received = reader.join().unwrap();
    let copy = dir.join("received.ulg");
    std::fs::write(&copy, &received).unwrap();
    let p = pyulog_summary(&copy, &dir);
    assert!(p["dropouts"].as_u64().unwrap() > 0, "{p}");
    // Data goes; the logged strings of what was dropped are kept.
    let messages: Vec<&str> = p["messages"]
        .as_array()
        .unwrap()
        .iter()
        .filter_map(|m| m.as_str())
        .collect();
    for m in ["Disarmed", "Armed", "Flight mode: mission"] {
        assert!(messages.contains(&m), "{m:?} missing: {messages:?}");
    }
    assert!(p["topics"]["sensor_combined"].as_u64().unwrap() > 0, "{p}");
    let info = stdout_of(rtflight().args(["log", "info"]).arg(&copy));
    assert!(!info.contains("dropouts: 0 "), "{info}");
    let _ = std::fs::remove_dir_all(&dir);
}

/// Every failsafe transition of the stack's processes is a logged message at the stack time
/// it happened: a fault the plant injects, the estimator's failover from a stuck gyro of three
/// and its barometer unhealthy, each engaged and cleared.
#[test]
fn a_fly_log_says_every_sensor_fault_and_failover_when_it_happened() {
    let dir = common::temp_dir("ulog-events");
    let (vehicle, config) = common::config_with(
        "ulogevents",
        "\n[[faults.sensor]]\nsensor = \"gyro\"\ninstance = 1\nfailure = \"stuck\"\nstart = 12.0\nduration = 2.0\n\
         \n[[faults.sensor]]\nsensor = \"baro\"\nfailure = \"garbage\"\nstart = 20.0\nduration = 2.0\n",
    );
    let log = dir.join("fly.ulg");
    let (stack, _) = fly_paper_logged(&vehicle, &config, &log);
    common::assert_nothing_left(&stack);
    let script = r#"
import json, sys
from pyulog import ULog
u = ULog(sys.argv[1])
print(json.dumps([[m.timestamp * 1e-6, m.message] for m in u.logged_messages]))
"#;
    let v = pyulog_script(script, &log);
    let messages: Vec<(f64, String)> = v
        .as_array()
        .unwrap()
        .iter()
        .map(|m| (m[0].as_f64().unwrap(), m[1].as_str().unwrap().to_owned()))
        .collect();
    let at = |text: &str| {
        messages
            .iter()
            .find(|(_, m)| m == text)
            .map(|(t, _)| *t)
            .unwrap_or_else(|| panic!("no {text:?} in {messages:?}"))
    };
    assert!((at("plant: gyro fault") - 12.0).abs() < 0.01);
    let failover = at("estimator: gyro failover");
    assert!((12.0..12.5).contains(&failover), "{failover}");
    assert!(at("estimator: gyro failover cleared") > 14.0);
    assert!((at("plant: gyro fault cleared") - 14.0).abs() < 0.01);
    assert!((at("plant: baro fault") - 20.0).abs() < 0.01);
    let unhealthy = at("estimator: baro unhealthy");
    assert!((20.0..21.0).contains(&unhealthy), "{unhealthy}");
    // Garbage in the barometer's range is refused by the gate, and the first sample it
    // takes after the fault clears it.
    assert!(at("estimator: baro unhealthy cleared") >= 22.0);
    assert!(
        !messages
            .iter()
            .any(|(_, m)| m == "estimator: gyro unhealthy"),
        "the vote kept the filter's gyro healthy: {messages:?}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_chaos_runs_log_names_every_restart() {
    let dir = common::temp_dir("ulog-chaos");
    let (vehicle, config) = common::unique_config("ulogchaos", &[]);
    let log = dir.join("chaos.ulg");
    let mut stack = common::Stack::chaos(
        &vehicle,
        &config,
        &[
            "--kills",
            "2",
            "--roles",
            "attitude,mixer",
            "--log",
            log.to_str().unwrap(),
            "--json",
        ],
    );
    let done = stack.wait(std::time::Duration::from_secs(300));
    assert_eq!(done.code, Some(0), "{}\n{}", done.stdout, done.stderr);
    let p = pyulog_summary(&log, &dir);
    let restarts: Vec<&str> = p["messages"]
        .as_array()
        .unwrap()
        .iter()
        .filter_map(|m| m.as_str())
        .filter(|m| m.contains("restarted"))
        .collect();
    assert_eq!(restarts.len(), 2, "{p}");
    assert!(
        restarts
            .iter()
            .all(|m| m.starts_with("rtflight-attitude restarted")
                || m.starts_with("rtflight-mixer restarted")),
        "{restarts:?}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}
