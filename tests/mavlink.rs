//! The MAVLink hardware path, with the real processes: the actuator's MAVLink backend on the
//! wire, read here with the `mavlink` crate's own decoder (tests/peers/ has the pymavlink
//! peers). Each test flies its own vehicle on its own ports.
#![allow(
    clippy::float_cmp,
    reason = "the values compared are exact by construction (a zero, a copy, a parsed or decoded literal); a tolerance would hide a changed result"
)]
#![allow(
    clippy::panic,
    clippy::unwrap_used,
    clippy::expect_used,
    reason = "a test fails by panicking: an unwrap, expect or panic is its assertion, with the reason in the message"
)]

mod common;

use common::*;
use rtflight_link::MavMessage;
use rtflight_link::mavlink::dialects::common::{HilActuatorControlsFlags, MavModeFlag, MavType};
use std::net::UdpSocket;
use std::time::Duration;

/// Every MAVLink 2 message of one datagram.
fn decode(datagram: &[u8]) -> Vec<(rtflight_link::mavlink::MavHeader, MavMessage)> {
    let mut reader = rtflight_link::mavlink::MavlinkReader::new(datagram);
    let mut out = Vec::new();
    while let Ok(m) = reader.read_any_message::<MavMessage>() {
        out.push(m);
    }
    out
}

/// Collects what arrives on `socket` until `stop` is set.
fn collect(
    socket: UdpSocket,
    stop: std::sync::Arc<std::sync::atomic::AtomicBool>,
) -> std::thread::JoinHandle<Vec<(rtflight_link::mavlink::MavHeader, MavMessage)>> {
    socket
        .set_read_timeout(Some(Duration::from_millis(50)))
        .unwrap();
    std::thread::spawn(move || {
        let mut got = Vec::new();
        let mut buf = [0u8; 2048];
        while !stop.load(std::sync::atomic::Ordering::Acquire) {
            if let Ok(n) = socket.recv(&mut buf) {
                got.extend(decode(&buf[..n]));
            }
        }
        got
    })
}

#[test]
fn hil_outputs_go_on_the_wire_with_px4_conventions_while_the_mirrored_plant_flies_the_same_trajectory()
 {
    let _heavy = heavy();
    let socket = UdpSocket::bind("127.0.0.1:0").unwrap();
    let port = socket.local_addr().unwrap().port();
    let url = format!("\"udpout:127.0.0.1:{port}\"");
    let (vehicle, config) = unique_config(
        "hilmirror",
        &[
            ("backend", "\"mavlink\""),
            ("url", &url),
            ("mirror", "true"),
        ],
    );
    let dir = config.parent().unwrap().to_path_buf();
    let (fly_csv, sim_csv) = (dir.join("fly.csv"), dir.join("sim.csv"));
    let mission = repo("config/missions/paper.toml");
    let stop = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    let collector = collect(socket, stop.clone());
    let mut stack = Stack::fly(
        &vehicle,
        &config,
        &[
            "--json",
            "--mission",
            mission.to_str().unwrap(),
            "--truth-csv",
            fly_csv.to_str().unwrap(),
        ],
    );
    let out = stack.wait(Duration::from_secs(180));
    stop.store(true, std::sync::atomic::Ordering::Release);
    let got = collector.join().unwrap();
    assert_eq!(out.code, Some(0), "{}\n{}", out.stdout, out.stderr);
    let v = json(&out);
    assert_eq!(v["completed"], true, "{v}");

    // HIL_ACTUATOR_CONTROLS, one per actuator step (400 Hz of simulated time).
    let hil: Vec<_> = got
        .iter()
        .filter_map(|(h, m)| match m {
            MavMessage::HIL_ACTUATOR_CONTROLS(d) => Some((h, d)),
            _ => None,
        })
        .collect();
    let sim_s = v["sim_time_s"].as_f64().unwrap();
    let expected = sim_s * 400.0;
    assert!(
        (hil.len() as f64 - expected).abs() < expected * 0.01 + 5.0,
        "{} frames for {sim_s} s at 400 Hz",
        hil.len()
    );
    let mut armed = 0;
    let mut last_time = None;
    for (header, d) in &hil {
        assert_eq!((header.system_id, header.component_id), (1, 140));
        assert_eq!(
            d.flags,
            HilActuatorControlsFlags::HIL_ACTUATOR_CONTROLS_FLAGS_LOCKSTEP,
            "lockstep"
        );
        assert!(
            last_time.is_none_or(|t| d.time_usec > t),
            "time goes forward: {d:?}"
        );
        last_time = Some(d.time_usec);
        assert!(
            d.mode
                .contains(MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED)
        );
        if d.mode.contains(MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED) {
            armed += 1;
            assert!(
                d.controls[..4].iter().all(|c| (0.0..=1.0).contains(c)),
                "{d:?}"
            );
            assert_eq!(&d.controls[4..], &[0.0; 12], "only the four motors");
        } else {
            assert_eq!(d.controls, [0.0; 16], "disarmed is all zero: {d:?}");
        }
    }
    assert!(armed > hil.len() / 2, "{armed} of {} armed", hil.len());
    let (_, first) = hil.first().unwrap();
    assert!(
        !first.mode.contains(MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED),
        "the flight starts disarmed"
    );
    // Its HEARTBEAT says what it is.
    assert!(got.iter().any(|(h, m)| matches!(m,
        MavMessage::HEARTBEAT(hb) if hb.mavtype == MavType::MAV_TYPE_SERVO && h.component_id == 140)));
    // The actuator measured command → wire.
    assert!(
        out.stderr.contains("MAVLink outputs on udpout:"),
        "{}",
        out.stderr
    );

    // Nothing above the actuator knows: the mirrored plant flew what `rtflight sim` flies.
    sim_trajectory(Some(&config), &mission, &sim_csv);
    assert!(
        std::fs::read(&fly_csv).unwrap() == std::fs::read(&sim_csv).unwrap(),
        "the trajectories differ"
    );
    assert_nothing_left(&stack);
}

/// A config whose simulator link is on a port of its own.
fn simulator_config(tag: &str, extra: &[(&str, &str)]) -> (String, std::path::PathBuf) {
    let port = free_tcp_port();
    let (connect, serve) = (
        format!("\"tcpout:127.0.0.1:{port}\""),
        format!("\"tcpin:127.0.0.1:{port}\""),
    );
    let mut replace = vec![("connect", connect.as_str()), ("serve", serve.as_str())];
    replace.extend_from_slice(extra);
    unique_config(tag, &replace)
}

#[test]
fn the_whole_loop_closed_over_the_simulator_protocol_flies_paper_and_survey_the_same_every_run() {
    let _heavy = heavy();
    assert!(
        std::path::Path::new(env!("CARGO_BIN_EXE_rtflight"))
            .with_file_name("rtflight-bridge")
            .exists(),
        "build every binary first (cargo build --release --workspace)"
    );
    let mut paper_runs = Vec::new();
    for (mission, runs) in [("paper", 2), ("survey", 1)] {
        for run in 0..runs {
            let (vehicle, config) = simulator_config(&format!("mavsim{mission}{run}"), &[]);
            let csv = config.parent().unwrap().join("fly.csv");
            let path = repo(&format!("config/missions/{mission}.toml"));
            let mut stack = Stack::fly(
                &vehicle,
                &config,
                &[
                    "--json",
                    "--simulator",
                    "mavlink",
                    "--mission",
                    path.to_str().unwrap(),
                    "--truth-csv",
                    csv.to_str().unwrap(),
                ],
            );
            let out = stack.wait(Duration::from_secs(240));
            assert_eq!(
                out.code,
                Some(0),
                "{mission}: {}\n{}",
                out.stdout,
                out.stderr
            );
            let v = json(&out);
            assert_eq!(v["completed"], true, "{mission}: {v}");
            assert_eq!(v["waypoints_reached"], v["waypoints_total"]);
            // One HIL_ACTUATOR_CONTROLS per HIL_SENSOR: the simulator saw one answer per step.
            assert!(
                out.stderr.contains("rtflight-bridge:") && out.stderr.contains("0 undecodable"),
                "{}",
                out.stderr
            );
            if mission == "survey" {
                assert_eq!(v["landed"], true, "{v}");
                assert!(
                    v["final_position_error_m"].as_f64().unwrap() < common::LANDING_TOLERANCE_M,
                    "{v}"
                );
            } else {
                assert!(
                    v["final_position_error_m"].as_f64().unwrap() < common::LANDING_TOLERANCE_M,
                    "{v}"
                );
                paper_runs.push(std::fs::read_to_string(&csv).unwrap());
            }
            assert_nothing_left(&stack);
            assert!(
                processes_with(config.to_str().unwrap()).is_empty(),
                "the simulator outlived the flight"
            );
        }
    }
    assert!(paper_runs[0].lines().count() > 20_000, "short trajectory");
    assert!(paper_runs[0] == paper_runs[1], "two lockstep runs differ");
    // Against iceoryx2 only, the wire rounds GPS to its units (1e-7°, mm, cm/s): the same
    // flight within centimetres.
    let sim_csv = std::env::temp_dir().join(format!("rtflight-mavsim-{}.csv", std::process::id()));
    sim_trajectory(None, &repo("config/missions/paper.toml"), &sim_csv);
    let reference = std::fs::read_to_string(&sim_csv).unwrap();
    let _ = std::fs::remove_file(&sim_csv);
    let position = |row: &str| -> Vec<f64> {
        row.split(',')
            .skip(1)
            .take(3)
            .map(|x| x.parse().unwrap())
            .collect()
    };
    let (a, b) = (
        position(paper_runs[0].lines().last().unwrap()),
        position(reference.lines().last().unwrap()),
    );
    let gap = a
        .iter()
        .zip(&b)
        .map(|(x, y)| (x - y).powi(2))
        .sum::<f64>()
        .sqrt();
    assert!(
        gap < 0.05,
        "final positions {a:?} and {b:?} are {gap} m apart"
    );
}

#[test]
fn a_pymavlink_simulator_gets_exactly_one_answer_per_hil_sensor_from_the_bridge() {
    let _heavy = heavy();
    let port = free_tcp_port();
    let connect = format!("\"tcpout:127.0.0.1:{port}\"");
    let (vehicle, config) = unique_config(
        "pysim",
        &[("profile", "\"mavlink-sim\""), ("connect", &connect)],
    );
    let peer = Peer::start("sim_peer.py", &[&port.to_string(), "1000000"]);
    // Armed once the EKF fuses GPS (EKF2_REQ_GPS_H, 10 s after the fix), then the
    // takeoff: 25 s see it climb.
    let mut stack = Stack::fly(&vehicle, &config, &["--json", "--duration", "25"]);
    let out = stack.wait(Duration::from_secs(120));
    assert_eq!(out.code, Some(0), "{}\n{}", out.stdout, out.stderr);
    assert_eq!(json(&out)["duration_reached"], true);
    let v = peer.verdict(Duration::from_secs(30));
    assert_eq!(v["ended_by_stack"], true, "{v}");
    // 25 s at 800 Hz: every HIL_SENSOR answered but the one the stack stopped at.
    assert_eq!(v["sent"], 20000, "{v}");
    assert_eq!(v["answers"], 19999, "{v}");
    assert!(v["armed_frames"].as_u64().unwrap() > 1000, "{v}");
    assert!(
        v["max_altitude_m"].as_f64().unwrap() > 0.5,
        "the loop did not close: {v}"
    );
    assert_nothing_left(&stack);
}

#[test]
fn the_bridge_ends_the_flight_when_the_simulator_goes_away() {
    let _heavy = heavy();
    let port = free_tcp_port();
    let connect = format!("\"tcpout:127.0.0.1:{port}\"");
    let (vehicle, config) = unique_config(
        "pysimgone",
        &[("profile", "\"mavlink-sim\""), ("connect", &connect)],
    );
    let peer = Peer::start(
        "sim_peer.py",
        &[&port.to_string(), "1000000", "--close-after", "2000"],
    );
    let mut stack = Stack::fly(&vehicle, &config, &["--json"]);
    let out = stack.wait(Duration::from_secs(120));
    let v = peer.verdict(Duration::from_secs(30));
    assert_eq!(v["closed_at"], 2000);
    assert_eq!(out.code, Some(1), "{}\n{}", out.stdout, out.stderr);
    let j = json(&out);
    assert!(
        j["failure"]
            .as_str()
            .is_some_and(|f| f.contains("(rtflight-bridge) ended at step 2000")),
        "{j}"
    );
    assert!(
        out.stderr
            .contains("rtflight-bridge: the simulator closed the connection"),
        "{}",
        out.stderr
    );
    assert_nothing_left(&stack);
}

#[test]
fn pymavlink_reads_px4_conventions_off_the_actuator_over_udp_and_a_serial_pty() {
    let _heavy = heavy();
    // UDP, lockstep, the paper mission mirrored to the plant.
    let port = free_udp_port();
    let url = format!("\"udpout:127.0.0.1:{port}\"");
    let (vehicle, config) = unique_config(
        "pyhiludp",
        &[
            ("backend", "\"mavlink\""),
            ("url", &url),
            ("mirror", "true"),
        ],
    );
    let peer = Peer::start(
        "hil_listener.py",
        &[&format!("udpin:127.0.0.1:{port}"), "--lockstep"],
    );
    let mission = repo("config/missions/paper.toml");
    let mut stack = Stack::fly(
        &vehicle,
        &config,
        &["--json", "--mission", mission.to_str().unwrap()],
    );
    let out = stack.wait(Duration::from_secs(180));
    assert_eq!(out.code, Some(0), "{}\n{}", out.stdout, out.stderr);
    let sim_s = json(&out)["sim_time_s"].as_f64().unwrap();
    let v = peer.verdict(Duration::from_secs(30));
    let frames = v["frames"].as_f64().unwrap();
    assert!(
        (frames - sim_s * 400.0).abs() < sim_s * 4.0 + 5.0,
        "{frames} frames for {sim_s} s: {v}"
    );
    assert!(v["armed_frames"].as_f64().unwrap() > frames * 0.5, "{v}");
    assert_eq!(v["heartbeat"]["system"], 1, "{v}");
    assert_eq!(v["heartbeat"]["component"], 140, "{v}");
    assert_eq!(v["heartbeat"]["type"], 33, "MAV_TYPE_SERVO: {v}");
    assert_nothing_left(&stack);

    // Serial through a socat pty pair at 921600 baud, real time, a short hover. The ptys
    // live in the test's own directory (removed with the stack).
    let pty = PtyPair::new(&temp_dir("pyhilserial"));
    let url = format!("\"serial:{}:921600\"", pty.ours.display());
    let (vehicle, config) = unique_config(
        "pyhilserial",
        &[
            ("backend", "\"mavlink\""),
            ("url", &url),
            ("mirror", "true"),
        ],
    );
    let peer = Peer::start(
        "hil_listener.py",
        &[
            &format!("serial:{}:921600", pty.theirs.display()),
            "--realtime",
        ],
    );
    // Armed once the EKF fuses GPS (EKF2_REQ_GPS_H, 10 s after the fix).
    let mut stack = Stack::fly(
        &vehicle,
        &config,
        &["--json", "--realtime", "--duration", "20"],
    );
    let out = stack.wait(Duration::from_secs(60));
    assert_eq!(out.code, Some(0), "{}\n{}", out.stdout, out.stderr);
    let v = peer.verdict(Duration::from_secs(30));
    // 20 s at up to 400 Hz (the rate itself is a benchmark's figure, not this test's).
    let frames = v["frames"].as_f64().unwrap();
    assert!(frames > 3750.0, "{v}");
    assert!(v["armed_frames"].as_f64().unwrap() > 0.0, "{v}");
    assert_eq!(v["heartbeat"]["component"], 140, "{v}");
    assert_nothing_left(&stack);
}

/// HIL_ACTUATOR_CONTROLS as they arrive: (arrival, armed, controls).
type Frames = std::sync::Arc<std::sync::Mutex<Vec<(std::time::Instant, bool, [f32; 16])>>>;

fn hil_frames(message: &MavMessage) -> Option<(bool, [f32; 16])> {
    match message {
        MavMessage::HIL_ACTUATOR_CONTROLS(d) => Some((
            d.mode.contains(MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED),
            d.controls,
        )),
        _ => None,
    }
}

#[test]
fn stale_motor_commands_put_disarmed_frames_on_the_wire_within_the_hold_plus_one_frame() {
    let _heavy = heavy();
    let socket = UdpSocket::bind("127.0.0.1:0").unwrap();
    let port = socket.local_addr().unwrap().port();
    let url = format!("\"udpout:127.0.0.1:{port}\"");
    // The stopped mixer must stay stopped (not be found hung and restarted).
    let (vehicle, config) = unique_config(
        "hilstale",
        &[
            ("backend", "\"mavlink\""),
            ("url", &url),
            ("mirror", "true"),
            ("hang_timeout_ms", "60000"),
        ],
    );
    let frames: Frames = Default::default();
    let stop = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    let reader = {
        let (frames, stop) = (frames.clone(), stop.clone());
        socket
            .set_read_timeout(Some(Duration::from_millis(20)))
            .unwrap();
        std::thread::spawn(move || {
            let mut buf = [0u8; 2048];
            while !stop.load(std::sync::atomic::Ordering::Acquire) {
                if let Ok(n) = socket.recv(&mut buf) {
                    let now = std::time::Instant::now();
                    for (_, m) in decode(&buf[..n]) {
                        if let Some((armed, c)) = hil_frames(&m) {
                            frames.lock().unwrap().push((now, armed, c));
                        }
                    }
                }
            }
        })
    };
    let mut stack = Stack::fly(&vehicle, &config, &["--realtime"]);
    let wait_for = |from: usize, want: &dyn Fn(bool, &[f32; 16]) -> bool| {
        let deadline = std::time::Instant::now() + Duration::from_secs(30);
        loop {
            if let Some(i) = frames.lock().unwrap()[from..]
                .iter()
                .position(|(_, a, c)| want(*a, c))
            {
                return from + i;
            }
            assert!(std::time::Instant::now() < deadline, "no such frame");
            std::thread::sleep(Duration::from_millis(2));
        }
    };
    let first_armed = wait_for(0, &|armed, c| armed && c[0] > 0.0);
    std::thread::sleep(Duration::from_millis(500));
    let mixer = stack.primary("mixer").unwrap();
    let before = frames.lock().unwrap().len();
    // SAFETY: kill(2) on a process of this test's stack.
    unsafe { libc::kill(mixer, libc::SIGSTOP) };
    let stopped = std::time::Instant::now();
    let disarmed = wait_for(before, &|armed, c| !armed && *c == [0.0; 16]);
    let at = frames.lock().unwrap()[disarmed].0;
    let after = at.duration_since(stopped);
    // SAFETY: as above.
    unsafe { libc::kill(mixer, libc::SIGCONT) };
    let resumed = wait_for(disarmed, &|armed, _| armed);
    println!(
        "first armed frame #{first_armed}; disarmed frame on the wire {after:?} after the mixer stopped (hold 100 ms, frame 2.5 ms); armed again at #{resumed}"
    );
    // The last command was published at most a frame before the stop; the hold is 100 ms,
    // and the actuator wakes at least every 10 ms without commands.
    assert!(
        after >= Duration::from_millis(85),
        "before the hold: {after:?}"
    );
    assert!(
        after <= Duration::from_millis(100 + 10 + 3 + 20),
        "later than hold + one idle tick + one frame (+20 ms scheduling): {after:?}"
    );
    // Frames never stopped while the commands were stale (every idle tick sends one).
    let gaps: Vec<Duration> = frames.lock().unwrap()[before..resumed]
        .windows(2)
        .map(|w| w[1].0.duration_since(w[0].0))
        .collect();
    let longest = gaps.iter().max().copied().unwrap_or_default();
    assert!(
        longest < Duration::from_millis(60),
        "a {longest:?} hole on the wire"
    );
    // SAFETY: as above.
    unsafe { libc::kill(stack.pid(), libc::SIGTERM) };
    let out = stack.wait(Duration::from_secs(30));
    stop.store(true, std::sync::atomic::Ordering::Release);
    reader.join().unwrap();
    assert_eq!(out.code, Some(143), "{}\n{}", out.stdout, out.stderr);
    assert_nothing_left(&stack);
}

#[test]
fn the_actuator_reconnects_when_its_tcp_peer_goes_away_and_counts_what_it_could_not_send() {
    let _heavy = heavy();
    let listener = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    let port = listener.local_addr().unwrap().port();
    let url = format!("\"tcpout:127.0.0.1:{port}\"");
    let (vehicle, config) = unique_config(
        "hilreconnect",
        &[
            ("backend", "\"mavlink\""),
            ("url", &url),
            ("mirror", "true"),
        ],
    );
    let mut stack = Stack::fly(&vehicle, &config, &["--realtime"]);
    // Everything that arrives within the window, decoded afterwards.
    let count_frames = |stream: &mut std::net::TcpStream, for_how_long: Duration| {
        use std::io::Read;
        stream
            .set_read_timeout(Some(Duration::from_millis(50)))
            .unwrap();
        let until = std::time::Instant::now() + for_how_long;
        let mut bytes = Vec::new();
        let mut buf = [0u8; 4096];
        while std::time::Instant::now() < until {
            match stream.read(&mut buf) {
                Ok(0) => break,
                Ok(n) => bytes.extend_from_slice(&buf[..n]),
                Err(_) => {}
            }
        }
        decode(&bytes)
            .iter()
            .filter(|(_, m)| hil_frames(m).is_some())
            .count()
    };
    let (mut first, _) = listener.accept().unwrap();
    let before = count_frames(&mut first, Duration::from_secs(1));
    assert!(before > 50, "{before} frames in a second");
    // The peer goes away (its port closed: connections are refused) for a second, then
    // comes back on the same port.
    drop(first);
    drop(listener);
    std::thread::sleep(Duration::from_secs(1));
    let listener = std::net::TcpListener::bind(("127.0.0.1", port)).unwrap();
    let (mut second, _) = listener.accept().unwrap();
    let after = count_frames(&mut second, Duration::from_secs(1));
    if after <= 50 {
        // SAFETY: kill(2) on the launcher of this test's stack.
        unsafe { libc::kill(stack.pid(), libc::SIGTERM) };
        let out = stack.wait(Duration::from_secs(30));
        panic!(
            "{after} frames in a second after the reconnect:\n{}",
            out.stderr
        );
    }
    // SAFETY: kill(2) on the launcher of this test's stack.
    unsafe { libc::kill(stack.pid(), libc::SIGTERM) };
    let out = stack.wait(Duration::from_secs(30));
    assert_eq!(out.code, Some(143), "{}\n{}", out.stdout, out.stderr);
    let line = out
        .stderr
        .lines()
        .find(|l| l.contains("MAVLink outputs on tcpout:"))
        .unwrap_or_else(|| panic!("{}", out.stderr));
    let number = |label: &str| -> u64 {
        let before = line.split(label).next().unwrap();
        before
            .split_whitespace()
            .last()
            .unwrap()
            .parse()
            .unwrap_or_else(|_| panic!("{label} in {line}"))
    };
    assert!(number(" opens") >= 2, "{line}");
    assert!(
        number(" not sent") > 0,
        "frames while the peer was away: {line}"
    );
    assert_nothing_left(&stack);
}

/// A HIL_ACTUATOR_CONTROLS frame as received.
struct HilFrame {
    at: std::time::Instant,
    from: std::net::SocketAddr,
    sequence: u8,
    armed: bool,
}

/// The next HIL frame on `socket` within `timeout`.
fn next_hil_frame(socket: &UdpSocket, buf: &mut [u8], timeout: Duration) -> Option<HilFrame> {
    let deadline = std::time::Instant::now() + timeout;
    while std::time::Instant::now() < deadline {
        if let Ok((n, from)) = socket.recv_from(buf)
            && let Some((sequence, armed)) = decode(&buf[..n])
                .iter()
                .find_map(|(h, m)| hil_frames(m).map(|(armed, _)| (h.sequence, armed)))
        {
            return Some(HilFrame {
                at: std::time::Instant::now(),
                from,
                sequence,
                armed,
            });
        }
    }
    None
}

/// A real-time stack whose actuator sends HIL frames to a socket of this test (with `extra`
/// configuration), airborne, its queued frames read up to the first armed one.
fn airborne_hil_stack(tag: &str, extra: &[(&str, &str)]) -> (UdpSocket, Stack) {
    let socket = UdpSocket::bind("127.0.0.1:0").unwrap();
    let port = socket.local_addr().unwrap().port();
    let url = format!("\"udpout:127.0.0.1:{port}\"");
    let mut replace = vec![
        ("backend", "\"mavlink\""),
        ("url", url.as_str()),
        ("mirror", "true"),
    ];
    replace.extend_from_slice(extra);
    let (vehicle, config) = unique_config(tag, &replace);
    socket
        .set_read_timeout(Some(Duration::from_millis(20)))
        .unwrap();
    let stack = Stack::fly(&vehicle, &config, &["--realtime"]);
    stack.wait_until_airborne(Duration::from_secs(60));
    let mut buf = [0u8; 2048];
    let start = std::time::Instant::now();
    while !next_hil_frame(&socket, &mut buf, Duration::from_secs(1)).is_some_and(|f| f.armed) {
        assert!(start.elapsed() < Duration::from_secs(10), "no armed frame");
    }
    (socket, stack)
}

#[test]
fn a_killed_actuator_is_replaced_and_its_frames_resume_on_the_wire() {
    let _heavy = heavy();
    let (socket, mut stack) = airborne_hil_stack("hilkill", &[]);
    let mut buf = [0u8; 2048];
    let mut next_frame = |timeout: Duration| {
        next_hil_frame(&socket, &mut buf, timeout).map(|f| (f.at, f.sequence, f.armed))
    };
    let actuator = stack.primary("actuator").unwrap();
    // SAFETY: kill(2) on a process of this test's stack.
    unsafe { libc::kill(actuator, libc::SIGKILL) };
    let killed = std::time::Instant::now();
    // Frames already queued in the socket are the dead process's; the replacement's come
    // once its link is open: armed again (the plant is still flying).
    let mut resumed = None;
    while killed.elapsed() < Duration::from_secs(10) {
        if let Some((at, _, true)) = next_frame(Duration::from_millis(100))
            && stack.primary("actuator").is_some_and(|pid| pid != actuator)
        {
            resumed = Some(at.duration_since(killed));
            break;
        }
    }
    let resumed = resumed.expect("no armed frame from the replacement actuator");
    println!("armed HIL frames resumed {resumed:?} after the actuator was killed");
    // SAFETY: kill(2) on the launcher of this test's stack.
    unsafe { libc::kill(stack.pid(), libc::SIGTERM) };
    let out = stack.wait(Duration::from_secs(30));
    assert_eq!(out.code, Some(143), "{}\n{}", out.stdout, out.stderr);
    assert_nothing_left(&stack);
}

#[test]
fn with_an_active_standby_exactly_one_actuator_drives_the_link_and_the_standby_takes_it_over() {
    let _heavy = heavy();
    let (socket, mut stack) = airborne_hil_stack(
        "hilstandby",
        &[("[runtime.actuator] standby", "\"active\"")],
    );
    let mut buf = [0u8; 2048];
    let mut next_frame = |timeout: Duration| {
        next_hil_frame(&socket, &mut buf, timeout).map(|f| (f.at, f.from, f.armed))
    };
    // Two actuators run every step, one link: a second of frames, all from one sender.
    let mut senders = std::collections::BTreeSet::new();
    let mut frames = 0;
    let second = std::time::Instant::now();
    while second.elapsed() < Duration::from_secs(1) {
        if let Some((_, from, _)) = next_frame(Duration::from_millis(100)) {
            senders.insert(from);
            frames += 1;
        }
    }
    assert!(frames > 100, "{frames} frames in a second");
    assert_eq!(senders.len(), 1, "{senders:?}");
    let actuator = stack.primary("actuator").unwrap();
    // SAFETY: kill(2) on a process of this test's stack.
    unsafe { libc::kill(actuator, libc::SIGKILL) };
    let killed = std::time::Instant::now();
    // The standby, now the current instance, opens the link: armed frames from a new sender.
    let mut handed_over = None;
    while killed.elapsed() < Duration::from_secs(10) {
        if let Some((at, from, true)) = next_frame(Duration::from_millis(100))
            && !senders.contains(&from)
        {
            handed_over = Some(at.duration_since(killed));
            break;
        }
    }
    let handed_over = handed_over.expect("no armed frame from the standby that took over");
    println!("the standby's armed HIL frames came {handed_over:?} after the actuator was killed");
    // SAFETY: kill(2) on the launcher of this test's stack.
    unsafe { libc::kill(stack.pid(), libc::SIGTERM) };
    let out = stack.wait(Duration::from_secs(30));
    assert_eq!(out.code, Some(143), "{}\n{}", out.stdout, out.stderr);
    assert!(
        out.stderr
            .contains("the standby took over the MAVLink outputs"),
        "{}",
        out.stderr
    );
    assert_nothing_left(&stack);
}

/// An rc-override stack config talking to a board peer on `port`.
fn board_config(tag: &str, port: u16) -> (String, std::path::PathBuf) {
    let url = format!("\"udpout:127.0.0.1:{port}\"");
    unique_config(
        tag,
        &[
            ("backend", "\"mavlink\""),
            ("protocol", "\"rc-override\""),
            ("url", &url),
            ("mirror", "true"),
        ],
    )
}

#[test]
fn an_ardupilot_like_board_is_checked_then_driven_by_rc_override_and_read_back() {
    let _heavy = heavy();
    let port = free_udp_port();
    let (vehicle, config) = board_config("rcsafe", port);
    let peer = Peer::start("ardupilot_board.py", &[&format!("udpin:127.0.0.1:{port}")]);
    let mut stack = Stack::fly(
        &vehicle,
        &config,
        &["--json", "--realtime", "--duration", "22"],
    );
    let out = stack.wait(Duration::from_secs(90));
    assert_eq!(out.code, Some(0), "{}\n{}", out.stdout, out.stderr);
    assert!(
        out.stderr
            .contains("the board's parameters make its outputs safe"),
        "{}",
        out.stderr
    );
    let v = peer.verdict(Duration::from_secs(30));
    // Every parameter the check needs was asked for by name.
    for name in [
        "SERVO1_FUNCTION",
        "SERVO2_FUNCTION",
        "SERVO3_FUNCTION",
        "SERVO4_FUNCTION",
        "RC_OVERRIDE_TIME",
        "SYSID_MYGCS",
    ] {
        assert!(
            v["requested"].as_array().unwrap().iter().any(|r| r == name),
            "{name} never requested: {v}"
        );
    }
    assert_eq!(v["overrides_ignored"], 0, "{v}");
    assert!(v["overrides"].as_u64().unwrap() > 100, "{v}");
    // At most 50 Hz (a disarm may add one).
    assert!(v["override_max_per_second"].as_u64().unwrap() <= 52, "{v}");
    // Armed pulse widths went out, and the last ones are the disarmed values.
    assert!(v["max_motor_pwm"].as_u64().unwrap() > 1100, "{v}");
    assert_eq!(
        v["final_outputs"],
        serde_json::json!([1000, 1000, 1000, 1000])
    );
    // The actuator measured the readback round trip from SERVO_OUTPUT_RAW.
    let metrics = &json(&out)["latency"]["processes"]["actuator"]["metrics"];
    let rtt = &metrics["wire.readback_rtt"];
    assert!(rtt["count"].as_u64().is_some_and(|n| n > 10), "{rtt}");
    // Frames per wall second (recorded ×1000, so the µs columns read as frames): ~50 Hz of
    // overrides (plus a few parameter requests), none failed.
    let sent = &metrics["wire.frames_sent_per_s"];
    assert!(sent["count"].as_u64().is_some_and(|n| n >= 5), "{sent}");
    assert!(sent["max_us"].as_f64().is_some_and(|f| f <= 60.0), "{sent}");
    let failed = &metrics["wire.frames_failed_per_s"];
    assert_eq!(failed["max_us"].as_f64(), Some(0.0), "{failed}");
    assert_nothing_left(&stack);
}

#[test]
fn unsafe_board_parameters_refuse_the_outputs_name_each_bad_value_and_refuse_to_arm() {
    let _heavy = heavy();
    let port = free_udp_port();
    let (vehicle, config) = board_config("rcunsafe", port);
    let peer = Peer::start(
        "ardupilot_board.py",
        &[
            &format!("udpin:127.0.0.1:{port}"),
            "--param",
            "SERVO3_FUNCTION=33",
            "--param",
            "RC_OVERRIDE_TIME=3",
            "--param",
            "SYSID_MYGCS=1",
        ],
    );
    let mut stack = Stack::fly(
        &vehicle,
        &config,
        &["--json", "--realtime", "--duration", "20"],
    );
    let out = stack.wait(Duration::from_secs(60));
    // The board will never be driven: the stack refuses to arm, ends the run at once (not
    // at --duration) and exits non-zero, naming why.
    assert_eq!(out.code, Some(1), "{}\n{}", out.stdout, out.stderr);
    for why in [
        "refusing to drive the board's outputs",
        "SERVO3_FUNCTION = 33: not RCIN3 passthrough",
        "RC_OVERRIDE_TIME = 3 s",
        "SYSID_MYGCS = 1: not our system id 255",
        "rtflight-actuator arming check: outputs-refused",
    ] {
        assert!(out.stderr.contains(why), "{why:?} missing:\n{}", out.stderr);
    }
    let v = json(&out);
    assert_eq!(
        v["arming_refused"],
        serde_json::json!({
            "role": "actuator",
            "check": "outputs-refused",
            "reason": "the output board refused to be driven",
        }),
        "{v}"
    );
    assert!(
        v["failure"].as_str().is_some_and(
            |f| f.starts_with("arming refused: rtflight-actuator reports outputs-refused")
        ),
        "{v}"
    );
    assert_eq!(v["duration_reached"], false, "{v}");
    assert_eq!(v["waypoints_reached"], 0, "the mirror flew: {v}");
    let v = peer.verdict(Duration::from_secs(30));
    // Not one override went to the board, armed or not.
    assert_eq!(v["overrides"], 0, "{v}");
    assert_eq!(v["overrides_ignored"], 0, "{v}");
    assert_nothing_left(&stack);
}

#[test]
fn with_no_board_on_the_output_link_the_vehicle_never_arms_and_the_run_fails_naming_it() {
    let _heavy = heavy();
    // Nobody listens on this port: the board check is never answered.
    let (vehicle, config) = board_config("rcnoboard", free_udp_port());
    let mut stack = Stack::fly(
        &vehicle,
        &config,
        &["--json", "--realtime", "--duration", "8"],
    );
    let out = stack.wait(Duration::from_secs(60));
    assert_eq!(out.code, Some(1), "{}\n{}", out.stdout, out.stderr);
    let v = json(&out);
    assert_eq!(v["arming_refused"]["check"], "outputs-not-connected", "{v}");
    assert_eq!(v["arming_refused"]["role"], "actuator", "{v}");
    assert_eq!(v["duration_reached"], true, "{v}");
    assert_eq!(v["waypoints_reached"], 0, "{v}");
    assert!(
        out.stderr
            .contains("rtflight-actuator arming check: outputs-not-connected"),
        "{}",
        out.stderr
    );
    assert_nothing_left(&stack);
}

#[test]
fn the_shipped_companion_config_is_valid_and_says_what_its_comments_say() {
    let c = rtflight_config::Config::load(&repo("config/companion.toml")).unwrap();
    assert_eq!(c.stack.profile, rtflight_config::Profile::Companion);
    let link = c.output_link().unwrap().unwrap();
    assert_eq!(link.endpoint.to_string(), "serial:/dev/serial0:921600");
    assert_eq!(link.system_id, 255, "ArduPilot's default SYSID_MYGCS");
    assert!(matches!(
        link.protocol,
        rtflight_config::OutputProtocol::RcOverride { .. }
    ));
    assert!(!link.mirror, "no plant on a companion computer");
    // A companion profile without MAVLink outputs has nothing to drive.
    let e = rtflight_config::Config::parse("[stack]\nprofile = \"companion\"\n", "c.toml")
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("[stack] profile") && e.contains("backend = \"mavlink\""),
        "{e}"
    );
}

#[test]
fn a_companion_stack_reads_sensors_from_a_simulator_and_drives_a_board() {
    let _heavy = heavy();
    let sim_port = free_tcp_port();
    let board_port = free_udp_port();
    let (connect, url) = (
        format!("\"tcpout:127.0.0.1:{sim_port}\""),
        format!("\"udpout:127.0.0.1:{board_port}\""),
    );
    // The simulator also gets the outputs (mirror), so its vertical model flies.
    let (vehicle, config) = unique_config(
        "companion",
        &[
            ("profile", "\"companion\""),
            ("connect", &connect),
            ("backend", "\"mavlink\""),
            ("protocol", "\"rc-override\""),
            ("url", &url),
            ("mirror", "true"),
        ],
    );
    let board = Peer::start(
        "ardupilot_board.py",
        &[&format!("udpin:127.0.0.1:{board_port}")],
    );
    let simulator = Peer::start("sim_peer.py", &[&sim_port.to_string(), "1000000"]);
    // Armed once the EKF fuses GPS (10 s after the fix), then the takeoff.
    let mut stack = Stack::fly(&vehicle, &config, &["--json", "--duration", "25"]);
    let out = stack.wait(Duration::from_secs(120));
    assert_eq!(out.code, Some(0), "{}\n{}", out.stdout, out.stderr);
    let s = simulator.verdict(Duration::from_secs(30));
    assert_eq!(s["answers"], 19999, "{s}");
    assert!(s["max_altitude_m"].as_f64().unwrap() > 0.5, "{s}");
    let b = board.verdict(Duration::from_secs(30));
    assert!(b["max_motor_pwm"].as_u64().unwrap() > 1100, "{b}");
    assert_eq!(
        b["final_outputs"],
        serde_json::json!([1000, 1000, 1000, 1000])
    );
    assert_nothing_left(&stack);
}

#[test]
fn in_real_time_the_bridge_follows_the_simulators_clock() {
    let _heavy = heavy();
    let (vehicle, config) = simulator_config("mavsimrt", &[]);
    let mut stack = Stack::fly(
        &vehicle,
        &config,
        &[
            "--json",
            "--simulator",
            "mavlink",
            "--realtime",
            "--duration",
            "8",
        ],
    );
    let out = stack.wait(Duration::from_secs(90));
    assert_eq!(out.code, Some(0), "{}\n{}", out.stdout, out.stderr);
    let v = json(&out);
    assert_eq!(v["duration_reached"], true, "{v}");
    // The step numbers follow the simulator's time: 8 s of it, in about 8 s of wall time.
    let (sim, wall) = (
        v["sim_time_s"].as_f64().unwrap(),
        v["wall_time_s"].as_f64().unwrap(),
    );
    assert!((sim - 8.0).abs() < 0.01, "{v}");
    assert!(wall > 7.0, "faster than the simulator's clock: {wall} s");
    assert!(
        out.stderr.contains("rtflight-bridge:") && out.stderr.contains("0 undecodable"),
        "{}",
        out.stderr
    );
    // The bridge times the hop of each actuator answer it hands on (400 Hz for 8 s), as it
    // takes it: a wake-up, not a period.
    let hop = &v["latency"]["processes"]["plant"]["metrics"]["hop.actuator_outputs"];
    assert!(hop["count"].as_u64().unwrap() > 2000, "{hop}");
    assert!(hop["p50_us"].as_f64().unwrap() < 1000.0, "{hop}");
    assert_nothing_left(&stack);
}
