//! Flight logs read by a reader no one here wrote: `pyulog` (PyPI, in the test venv) opens
//! the ULog `rtflight sim --log` writes, its `ulog_info`, `ulog_params` and `ulog2csv`
//! tools list and convert it, and the values read back are the trajectory file's. Bad logs
//! give `rtflight log` a clear error.

#![allow(clippy::panic, clippy::unwrap_used, clippy::expect_used)]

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
    let stdout = stdout_of(
        rtflight()
            .args(["sim", "--mission"])
            .arg(common::repo("config/missions/paper.toml"))
            .arg("--log")
            .arg(&log)
            .arg("--trajectory")
            .arg(&csv),
    );
    assert!(
        stdout.contains(&format!("log: {}", log.display())),
        "{stdout}"
    );
    (log, csv)
}

const PX4_TOPICS: &[&str] = &[
    "sensor_combined",
    "vehicle_attitude",
    "vehicle_local_position",
    "vehicle_attitude_setpoint",
    "vehicle_angular_velocity",
    "actuator_motors",
    "actuator_outputs",
    "vehicle_status",
    "position_setpoint_triplet",
    "vehicle_local_position_groundtruth",
];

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
    let out = stdout_of(
        Command::new(common::venv_python("pyulog"))
            .args(["-c", script])
            .arg(&log),
    );
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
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

fn rtflight_topic_names() -> Vec<&'static str> {
    rtflight_ulog::topics::Topic::ALL
        .iter()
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
        ("position.svg", &["x setpoint", "z setpoint"][..]),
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

fn replay(log: &Path, args: &[&str], out: &Path) -> String {
    stdout_of(
        rtflight()
            .args(["log", "replay"])
            .arg(log)
            .args(["--law", "attitude", "--out"])
            .arg(out)
            .args(args),
    )
}

#[test]
fn replaying_the_attitude_law_reproduces_the_log_bit_for_bit_and_a_changed_gain_moves_it() {
    // The flight ran with a roll-rate gain other than the default: replay must take the
    // log's parameters, not the embedded configuration's.
    let (_, config) = common::unique_config("ulog-replay", &[("MC_ROLLRATE_P", "0.17")]);
    let dir = config.parent().unwrap().to_path_buf();
    let log = dir.join("flight.ulg");
    stdout_of(
        rtflight()
            .args(["sim", "--config"])
            .arg(&config)
            .arg("--mission")
            .arg(common::repo("config/missions/paper.toml"))
            .arg("--log")
            .arg(&log),
    );
    let same = dir.join("same.csv");
    let text = replay(&log, &[], &same);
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
    let text = replay(&log, &["--param", "MC_ROLLRATE_P=0.3"], &changed);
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
