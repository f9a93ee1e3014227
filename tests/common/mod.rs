//! Shared helpers of the integration tests.
#![allow(
    dead_code,
    reason = "a test fails by panicking: an unwrap, expect or panic is its assertion, with the reason in the message"
)]
#![allow(
    clippy::expect_used,
    clippy::unwrap_used,
    clippy::panic,
    reason = "each test binary uses a different subset Test helpers: a failed expect is a failed test, with the reason in the message"
)]

use rtflight_config::Config;
use rtflight_laws::control::control_math::AttitudeSetpointConversion;
use rtflight_laws::math::Vec3d;
use rtflight_laws::mission::Mission;
use rtflight_laws::sim::{FlightRecorder, ReferenceSim, mission_final_target};
use rtflight_laws::stages::{GroundTruth, VehicleStatus};

/// How far from its last waypoint a landed vehicle may truly be [m]: it lands where its
/// estimate says, and the plant's GPS error wanders 0.4 m 1σ per horizontal axis
/// (`[plant] gps_wander_horizontal`), so about 3σ of the radial error.
pub const LANDING_TOLERANCE_M: f64 = 1.5;

/// Path of a file in the repository.
pub fn repo(path: &str) -> std::path::PathBuf {
    std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join(path)
}

/// The embedded default configuration.
pub fn default_config() -> Config {
    Config::embedded_default().expect("embedded default config")
}

/// The embedded configuration as `rtflight sim --mission config/missions/<name>.toml` flies
/// it: with the mission's own setpoint generation, if it names one (the paper: "v1.6.5").
pub fn config_for(name: &str) -> Config {
    let path = repo(&format!("config/missions/{name}.toml"));
    rtflight_config::Flight::load(None, Some(&path), &Default::default())
        .expect("config")
        .config
}

/// A mission file from `config/missions/`.
pub fn mission(name: &str) -> Mission {
    rtflight_config::load_mission(&repo(&format!("config/missions/{name}.toml")))
        .expect("mission")
        .mission
}

/// Result of a reference run.
pub struct Run {
    pub truth: Vec<GroundTruth>,
    pub status: VehicleStatus,
    pub recorder: FlightRecorder,
    pub target: Vec3d,
}

impl Run {
    /// Final ground truth.
    pub fn last(&self) -> &GroundTruth {
        self.truth.last().expect("at least one step")
    }
    /// Yaw of the final attitude [deg].
    pub fn final_yaw_deg(&self) -> f64 {
        let q = self.last().attitude;
        (2.0 * (q.w * q.k + q.i * q.j))
            .atan2(1.0 - 2.0 * (q.j * q.j + q.k * q.k))
            .to_degrees()
    }
    /// Distance of the final position from the mission's final target [m].
    pub fn final_error(&self) -> f64 {
        self.recorder.final_error(&self.target)
    }
}

/// Flies `mission` in the in-process reference until it completes (or `max_s` elapse).
pub fn fly(
    config: &Config,
    mission: &Mission,
    conversion: AttitudeSetpointConversion,
    max_s: f64,
) -> Run {
    let mut params = config
        .stack_params(&(*mission).into())
        .expect("stack params");
    params.position.control.attitude_setpoint_conversion = conversion;
    let mut sim = ReferenceSim::new(&params).expect("sim");
    let steps = (max_s * f64::from(params.schedule.rates().physics_hz)) as u64;
    let mut truth = Vec::with_capacity(steps as usize);
    let mut recorder = FlightRecorder::default();
    for _ in 0..steps {
        let t = sim.step();
        recorder.observe(&t);
        truth.push(t);
        if sim.status().is_some_and(|s| s.mission_completed) {
            break;
        }
    }
    Run {
        truth,
        status: sim.status().unwrap_or_default(),
        recorder,
        target: mission_final_target(mission, config.plant.home_lat, config.plant.home_lon),
    }
}

/// A fresh directory for one test (removed by the test when it passes).
pub fn temp_dir(name: &str) -> std::path::PathBuf {
    let dir = std::env::temp_dir().join(format!("rtflight-test-{name}-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    dir
}

/// A [`unique_config`] with `toml` (tables such as `[[faults.sensor]]`) appended.
pub fn config_with(tag: &str, toml: &str) -> (String, std::path::PathBuf) {
    let (vehicle, path) = unique_config(tag, &[]);
    let mut text = std::fs::read_to_string(&path).expect("the config just written");
    text.push_str(toml);
    std::fs::write(&path, text).expect("the config rewritten");
    (vehicle, path)
}

/// A config file that is the default one with a unique vehicle name (and optional extra
/// `(key, value)` replacements of whole lines `key = ...`; a key written `[section] key`
/// replaces only that section's), so tests run in parallel. The
/// ground-station endpoint is off (`[gcs] enabled = false`) unless a replacement turns it on,
/// and so is the flight log by default (`[logger] log_flights = false`; `--log FILE` still
/// writes one): the tests of the control loop measure the loop alone, and `tests/gcs.rs` and
/// `tests/ulog.rs` run the others.
pub fn unique_config(tag: &str, replace: &[(&str, &str)]) -> (String, std::path::PathBuf) {
    let mut replace = replace.to_vec();
    if !replace.iter().any(|(k, _)| *k == "enabled") {
        replace.push(("enabled", "false"));
    }
    if !replace.iter().any(|(k, _)| *k == "log_flights") {
        replace.push(("log_flights", "false"));
    }
    // The tests read logs at every sample (replay, rates); the default profile is tested
    // on its own.
    if !replace.iter().any(|(k, _)| *k == "[logger] profile") {
        replace.push(("[logger] profile", "\"full\""));
    }
    let replace = replace.as_slice();
    let vehicle = format!(
        "t{}{}",
        tag.chars()
            .filter(char::is_ascii_alphanumeric)
            .collect::<String>(),
        std::process::id()
    );
    let mut text = String::new();
    let mut section = String::new();
    for line in rtflight_config::DEFAULT_CONFIG.lines() {
        if let Some(rest) = line.trim_start().strip_prefix('[') {
            section = rest.split(']').next().unwrap_or("").to_owned();
        }
        let key = line.split('=').next().unwrap_or("").trim();
        let qualified = format!("[{section}] {key}");
        let replaced = if key == "name" {
            Some(format!("name = \"{vehicle}\""))
        } else {
            replace
                .iter()
                .find(|(k, _)| *k == qualified)
                .or_else(|| replace.iter().find(|(k, _)| *k == key))
                .map(|(_, v)| format!("{key} = {v}"))
        };
        text.push_str(replaced.as_deref().unwrap_or(line));
        text.push('\n');
    }
    let dir = temp_dir(tag);
    let path = dir.join("config.toml");
    std::fs::write(&path, text).expect("write config");
    (vehicle, path)
}

/// Files of `vehicle`'s stack in /dev/shm other than iceoryx2's one persistent management file.
pub fn leftover_shm(vehicle: &str) -> Vec<String> {
    rtflight_msg::shm_files(vehicle, rtflight_msg::ShmFiles::Resources)
}

/// Pids of live processes whose command line contains `needle`.
pub fn processes_with(needle: &str) -> Vec<(i32, String)> {
    let mut found = Vec::new();
    let Ok(dir) = std::fs::read_dir("/proc") else {
        return found;
    };
    for entry in dir.flatten() {
        let Ok(pid) = entry.file_name().to_string_lossy().parse::<i32>() else {
            continue;
        };
        let Ok(cmdline) = std::fs::read(entry.path().join("cmdline")) else {
            continue;
        };
        let cmdline = String::from_utf8_lossy(&cmdline).replace('\0', " ");
        // Zombies have an empty command line; they are not running.
        if cmdline.contains(needle) {
            found.push((pid, cmdline));
        }
    }
    found
}

/// `true` if `pid` is a spare standing by (its environment says so).
pub fn is_spare(pid: i32) -> bool {
    let needle = format!("{}=1", rtflight_runtime::restore::SPARE_ENV);
    std::fs::read(format!("/proc/{pid}/environ"))
        .map(|env| env.split(|b| *b == 0).any(|kv| kv == needle.as_bytes()))
        .unwrap_or(false)
}

/// The stack's processes must be built: `cargo build --release --workspace`.
pub fn require_stack_binaries() {
    let dir = std::path::Path::new(env!("CARGO_BIN_EXE_rtflight"))
        .parent()
        .expect("bin dir")
        .to_path_buf();
    for role in rtflight_laws::schedule::Role::ALL {
        let path = dir.join(format!("rtflight-{}", role.name()));
        assert!(
            path.exists(),
            "{} is missing: build the stack first with `cargo build --release --workspace` (README's test command does)",
            path.display()
        );
    }
}

/// A running `rtflight fly` with a watchdog; on drop it kills whatever is left of the stack
/// (so a failing test leaves nothing behind) and removes the vehicle's files.
pub struct Stack {
    pub child: Option<std::process::Child>,
    pub vehicle: String,
    pub config: std::path::PathBuf,
    stdout: Option<std::thread::JoinHandle<String>>,
    stderr: Option<std::thread::JoinHandle<String>>,
}

/// What a finished `rtflight fly` printed.
pub struct Finished {
    pub code: Option<i32>,
    pub stdout: String,
    pub stderr: String,
}

impl Stack {
    /// Starts `rtflight fly --config <config> <args…>`.
    pub fn fly(vehicle: &str, config: &std::path::Path, args: &[&str]) -> Self {
        Self::run("fly", vehicle, config, args)
    }

    /// Starts `rtflight chaos --config <config> <args…>`.
    pub fn chaos(vehicle: &str, config: &std::path::Path, args: &[&str]) -> Self {
        Self::run("chaos", vehicle, config, args)
    }

    /// Starts `rtflight <command> --config <config> <args…>` (`command` may be a
    /// subcommand's words, `bench soak`).
    pub fn run(command: &str, vehicle: &str, config: &std::path::Path, args: &[&str]) -> Self {
        Self::run_with_env(command, vehicle, config, args, &[])
    }

    /// [`Stack::run`] with these environment variables set for the launcher.
    pub fn run_with_env(
        command: &str,
        vehicle: &str,
        config: &std::path::Path,
        args: &[&str],
        env: &[(&str, &str)],
    ) -> Self {
        require_stack_binaries();
        use std::io::Read;
        let mut child = std::process::Command::new(env!("CARGO_BIN_EXE_rtflight"))
            .envs(env.iter().copied())
            .args(command.split_whitespace())
            .arg("--config")
            .arg(config)
            .args(args)
            .stdout(std::process::Stdio::piped())
            .stderr(std::process::Stdio::piped())
            .spawn()
            .expect("spawn rtflight fly");
        let mut out = child.stdout.take().expect("stdout");
        let mut err = child.stderr.take().expect("stderr");
        let stdout = std::thread::spawn(move || {
            let mut s = String::new();
            let _ = out.read_to_string(&mut s);
            s
        });
        let stderr = std::thread::spawn(move || {
            let mut s = String::new();
            let _ = err.read_to_string(&mut s);
            s
        });
        Self {
            child: Some(child),
            vehicle: vehicle.to_owned(),
            config: config.to_path_buf(),
            stdout: Some(stdout),
            stderr: Some(stderr),
        }
    }

    /// The launcher's pid.
    pub fn pid(&self) -> i32 {
        self.child.as_ref().map_or(0, |c| c.id() as i32)
    }

    /// Processes of this stack, spares included (the launcher's children carry the config
    /// path).
    pub fn children(&self) -> Vec<(i32, String)> {
        let needle = self.config.display().to_string();
        processes_with(&needle)
            .into_iter()
            .filter(|(pid, cmd)| *pid != self.pid() && cmd.contains("rtflight-"))
            .collect()
    }

    /// The role processes of this stack that were not started as spares (the ground-station
    /// endpoint and the flight logger, beside the loop, are not ones).
    pub fn primaries(&self) -> Vec<(i32, String)> {
        self.children()
            .into_iter()
            .filter(|(pid, cmd)| {
                !is_spare(*pid) && !cmd.contains("rtflight-gcs") && !cmd.contains("rtflight-logger")
            })
            .collect()
    }

    /// Waits (at most `timeout`) for the launcher to exit.
    pub fn wait(&mut self, timeout: std::time::Duration) -> Finished {
        let deadline = std::time::Instant::now() + timeout;
        let mut child = self.child.take().expect("running");
        let status = loop {
            if let Some(s) = child.try_wait().expect("try_wait") {
                break Some(s);
            }
            if std::time::Instant::now() > deadline {
                let _ = child.kill();
                let _ = child.wait();
                break None;
            }
            std::thread::sleep(std::time::Duration::from_millis(20));
        };
        let stdout = self
            .stdout
            .take()
            .map(|h| h.join().unwrap_or_default())
            .unwrap_or_default();
        let stderr = self
            .stderr
            .take()
            .map(|h| h.join().unwrap_or_default())
            .unwrap_or_default();
        let Some(status) = status else {
            panic!(
                "rtflight fly did not finish within {timeout:?}\nstdout:\n{stdout}\nstderr:\n{stderr}"
            );
        };
        Finished {
            code: status.code().or_else(|| {
                std::os::unix::process::ExitStatusExt::signal(&status).map(|s| 128 + s)
            }),
            stdout,
            stderr,
        }
    }

    /// Waits until the launcher's stderr-visible progress says the flight is under way, by
    /// polling the plant's presence (its process exists) and a short delay.
    pub fn wait_until_flying(&self, timeout: std::time::Duration) {
        let deadline = std::time::Instant::now() + timeout;
        while std::time::Instant::now() < deadline {
            if self.primaries().len() == 7 {
                std::thread::sleep(std::time::Duration::from_millis(1500));
                return;
            }
            std::thread::sleep(std::time::Duration::from_millis(20));
        }
        panic!("the stack did not start within {timeout:?}");
    }
}

impl Stack {
    /// Waits until the simulated vehicle is 2 m above the ground (its ground truth says so).
    /// It watches as soon as every role's process is up (the watcher's node must not be there
    /// before the launcher looks for a live stack of the vehicle): a lockstep flight runs at
    /// some 40× real time, so a survey is airborne for little more than a second of wall time.
    pub fn wait_until_airborne(&self, timeout: std::time::Duration) {
        use rtflight_runtime::InputPort;
        let started = std::time::Instant::now() + timeout;
        // Seven roles (an active standby adds its second instance).
        while self.primaries().len() < 7 {
            assert!(
                std::time::Instant::now() < started,
                "the stack did not start within {timeout:?}"
            );
            std::thread::sleep(std::time::Duration::from_millis(5));
        }
        let node = rtflight_msg::create_node(&self.vehicle, "rtflight-test-watch").expect("node");
        let truth: rtflight_runtime::Input<rtflight_msg::GroundTruth> =
            rtflight_runtime::ports::subscribe_standalone(
                &node,
                &self.vehicle,
                <rtflight_msg::GroundTruth as rtflight_msg::Wire>::NAME,
            )
            .expect("ground truth");
        let deadline = std::time::Instant::now() + timeout;
        while std::time::Instant::now() < deadline {
            truth.drain();
            if truth
                .latest_received()
                .is_some_and(|t| -t.value.position.z > 2.0)
            {
                return;
            }
            std::thread::sleep(std::time::Duration::from_millis(10));
        }
        panic!("the vehicle was not airborne within {timeout:?}");
    }

    /// The pid of the process running `role` now, as the supervisor says (a spare that took
    /// over is the primary; a spare standing by is not).
    pub fn primary(&self, role: &str) -> Option<i32> {
        use rtflight_runtime::InputPort;
        let role = rtflight_laws::schedule::Role::from_name(role)?;
        let node = rtflight_msg::create_node(&self.vehicle, "rtflight-test-watch").ok()?;
        let state: rtflight_runtime::Input<rtflight_msg::SupervisorState> =
            rtflight_runtime::ports::subscribe_standalone(
                &node,
                &self.vehicle,
                <rtflight_msg::SupervisorState as rtflight_msg::Wire>::NAME,
            )
            .ok()?;
        // History reaches a new subscriber with the supervisor's next publication (≤ 100 ms).
        let deadline = std::time::Instant::now() + std::time::Duration::from_secs(2);
        while std::time::Instant::now() < deadline {
            state.drain();
            if let Some(s) = state.latest_received() {
                let r = s.value.role(role);
                return (r.pid != 0 && r.supervised() == Ok(rtflight_msg::Supervised::Up))
                    .then_some(r.pid as i32);
            }
            std::thread::sleep(std::time::Duration::from_millis(5));
        }
        None
    }
}

impl Drop for Stack {
    fn drop(&mut self) {
        if let Some(mut c) = self.child.take() {
            let _ = c.kill();
            let _ = c.wait();
        }
        // Killed until none is left (a zombie's command line is empty): a process that takes
        // long to die (a large mlocked address space) would otherwise still look alive to the
        // dead-node cleanup below, and leave its files behind.
        let deadline = std::time::Instant::now() + std::time::Duration::from_secs(5);
        loop {
            let left = self.children();
            if left.is_empty() || std::time::Instant::now() > deadline {
                break;
            }
            for (pid, _) in left {
                // SAFETY: kill(2) on a process of this test's own stack.
                unsafe { libc::kill(pid, libc::SIGKILL) };
            }
            std::thread::sleep(std::time::Duration::from_millis(20));
        }
        // Reaping by the (dead) launcher is gone; give the kernel a moment, then let
        // iceoryx2's dead-node cleanup remove what the killed processes held.
        std::thread::sleep(std::time::Duration::from_millis(100));
        if let Ok(node) = rtflight_msg::create_node(&self.vehicle, "rtflight-test-cleanup") {
            node.try_cleanup_dead_nodes();
        }
        remove_management_file(&self.vehicle);
        if let Some(dir) = self.config.parent() {
            let _ = std::fs::remove_dir_all(dir);
        }
    }
}

/// Removes iceoryx2's persistent management file of a test's (unique, finished) vehicle.
pub fn remove_management_file(vehicle: &str) {
    rtflight_msg::remove_shm_files(vehicle, rtflight_msg::ShmFiles::Management);
}

/// Waits (up to 5 s, for the kernel to finish tearing exited processes down) until `stack`
/// has no process and no shared-memory file left, and fails the test naming what is left.
pub fn assert_nothing_left(stack: &Stack) {
    for _ in 0..250 {
        if stack.children().is_empty() && leftover_shm(&stack.vehicle).is_empty() {
            return;
        }
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    assert!(
        stack.children().is_empty(),
        "processes left: {:?}",
        stack.children()
    );
    assert!(
        leftover_shm(&stack.vehicle).is_empty(),
        "shared memory left: {:?}",
        leftover_shm(&stack.vehicle)
    );
}

/// The JSON object a finished `rtflight … --json` command printed, after asserting it
/// succeeded (its stderr in the failure).
pub fn succeeded_json(out: &std::process::Output) -> serde_json::Value {
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout)
        .unwrap_or_else(|e| panic!("not JSON ({e}):\n{}", String::from_utf8_lossy(&out.stdout)))
}

/// The JSON object a `--json` run printed.
pub fn json(out: &Finished) -> serde_json::Value {
    serde_json::from_str(out.stdout.trim())
        .unwrap_or_else(|e| panic!("not JSON ({e}):\n{}\n{}", out.stdout, out.stderr))
}

/// Tests whose assertions depend on the machine not being saturated (control quality in real
/// time), and the CPU-heavy lockstep flights, take this lock so they never overlap (one lock
/// per test binary).
static HEAVY: std::sync::Mutex<()> = std::sync::Mutex::new(());

/// Takes [`HEAVY`].
pub fn heavy() -> std::sync::MutexGuard<'static, ()> {
    HEAVY
        .lock()
        .unwrap_or_else(std::sync::PoisonError::into_inner)
}

/// The seed paper's mission file, as a command-line argument.
pub fn paper() -> String {
    repo("config/missions/paper.toml").display().to_string()
}

/// Runs `rtflight chaos` on a unique configuration (with `replace`, as [`unique_config`])
/// and `args`: what it printed, its JSON, and nothing left behind.
pub fn chaos(tag: &str, replace: &[(&str, &str)], args: &[&str]) -> (Finished, serde_json::Value) {
    let (vehicle, config) = unique_config(tag, replace);
    let mut stack = Stack::chaos(&vehicle, &config, args);
    let out = stack.wait(std::time::Duration::from_secs(300));
    let v = json(&out);
    assert_nothing_left(&stack);
    (out, v)
}

/// A UDP port free on loopback now.
pub fn free_udp_port() -> u16 {
    std::net::UdpSocket::bind("127.0.0.1:0")
        .and_then(|s| s.local_addr())
        .expect("a free UDP port")
        .port()
}

/// A TCP port free on loopback now.
pub fn free_tcp_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0")
        .and_then(|s| s.local_addr())
        .expect("a free TCP port")
        .port()
}

/// Runs `rtflight sim` on `config` (the embedded default if `None`) and `mission`, writing its
/// trajectory to `csv`; fails the test if it fails.
pub fn sim_trajectory(
    config: Option<&std::path::Path>,
    mission: &std::path::Path,
    csv: &std::path::Path,
) {
    let mut command = std::process::Command::new(env!("CARGO_BIN_EXE_rtflight"));
    command.arg("sim");
    if let Some(c) = config {
        command.arg("--config").arg(c);
    }
    let sim = command
        .arg("--mission")
        .arg(mission)
        .arg("--truth-csv")
        .arg(csv)
        .output()
        .expect("run rtflight sim");
    assert!(
        sim.status.success(),
        "rtflight sim failed: {}",
        String::from_utf8_lossy(&sim.stderr)
    );
}

/// The rows of a numeric CSV (a `--trajectory` file, a `log replay` output), header skipped,
/// every field as `f64`.
pub fn trajectory_rows(path: &std::path::Path) -> Vec<Vec<f64>> {
    std::fs::read_to_string(path)
        .expect("read the trajectory")
        .lines()
        .skip(1)
        .map(|l| l.split(',').map(|f| f.parse().expect("a number")).collect())
        .collect()
}

/// The test command's virtualenv Python, with the Python `modules` (comma-separated) it must
/// import (scripts/test-all.sh installs pymavlink, pyserial and mavsdk there; without them
/// the tests fail, they never skip).
pub fn venv_python(modules: &str) -> std::path::PathBuf {
    let py = repo(".venv/bin/python");
    let ok = std::process::Command::new(&py)
        .args(["-c", &format!("import {modules}")])
        .output()
        .is_ok_and(|o| o.status.success());
    assert!(
        ok,
        "{} with {modules} is missing: run the README's test command (./scripts/test-all.sh), which installs them",
        py.display()
    );
    py
}

/// A `socat` pty pair (the test command installs socat): (our end, the peer's end).
pub struct PtyPair {
    child: std::process::Child,
    /// The stack's end.
    pub ours: std::path::PathBuf,
    /// The peer's end.
    pub theirs: std::path::PathBuf,
}

impl PtyPair {
    /// A pair with its links in `dir`.
    pub fn new(dir: &std::path::Path) -> Self {
        let (ours, theirs) = (dir.join("ttyB"), dir.join("ttyA"));
        let child = std::process::Command::new("socat")
            .arg(format!("pty,raw,echo=0,link={}", theirs.display()))
            .arg(format!("pty,raw,echo=0,link={}", ours.display()))
            .spawn()
            .expect("socat is missing: run the README's test command, which installs it");
        let deadline = std::time::Instant::now() + std::time::Duration::from_secs(5);
        while !(ours.exists() && theirs.exists()) {
            assert!(std::time::Instant::now() < deadline, "socat made no ptys");
            std::thread::sleep(std::time::Duration::from_millis(10));
        }
        Self {
            child,
            ours,
            theirs,
        }
    }
}

impl Drop for PtyPair {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// A pymavlink peer from tests/peers/, its JSON verdict read when it ends.
pub struct Peer {
    child: std::process::Child,
}

impl Peer {
    /// Starts `tests/peers/<script>` with `args`; returns once it says it listens.
    pub fn start(script: &str, args: &[&str]) -> Self {
        let child = std::process::Command::new(venv_python("pymavlink, serial"))
            .arg(repo(&format!("tests/peers/{script}")))
            .args(args)
            .stdout(std::process::Stdio::piped())
            .stderr(std::process::Stdio::piped())
            .spawn()
            .unwrap();
        let mut peer = Self { child };
        // Ready when it says it listens.
        use std::io::{BufRead, BufReader};
        let stderr = peer.child.stderr.take().unwrap();
        let mut line = String::new();
        BufReader::new(stderr).read_line(&mut line).unwrap();
        assert!(line.contains("listening"), "{script}: {line}");
        peer
    }

    /// Waits (at most `timeout`) for it to end, and returns its JSON verdict.
    pub fn verdict(mut self, timeout: std::time::Duration) -> serde_json::Value {
        let deadline = std::time::Instant::now() + timeout;
        while self.child.try_wait().unwrap().is_none() {
            assert!(
                std::time::Instant::now() < deadline,
                "the peer did not finish"
            );
            std::thread::sleep(std::time::Duration::from_millis(20));
        }
        let mut out = String::new();
        use std::io::Read;
        self.child
            .stdout
            .take()
            .unwrap()
            .read_to_string(&mut out)
            .unwrap();
        let v: serde_json::Value = serde_json::from_str(out.trim())
            .unwrap_or_else(|e| panic!("peer printed no verdict ({e}): {out}"));
        assert_eq!(v["ok"], true, "{v}");
        v
    }
}

impl Drop for Peer {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}
