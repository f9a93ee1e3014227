//! `rtflight bench mavlink`: what the MAVLink hardware path costs, each figure beside its
//! baseline from the same run on the same machine:
//! - command → wire (the actuator's `wire.command_to_write` histogram) over UDP and over a
//!   `socat` pty at 921600 baud, in real time;
//! - HIL_ACTUATOR_CONTROLS received per wall second against the 400 Hz the actuator runs at;
//! - the board source's sample → actuator latency over UDP and a pty at 921600, from the
//!   board's sample time, beside the plant's over iceoryx2 (both real time, 800 Hz);
//! - the lockstep real-time factor with the loop closed over PX4's simulator protocol
//!   (`--simulator mavlink`) against iceoryx2 only (medians of three interleaved pairs);
//! - the actuator's CPU per simulated second in MAVLink mode against the plain plant backend,
//!   and like for like: against the plant backend plus what the kernel charges for the same
//!   loopback sends alone (the plant backend makes no system call per frame).

use clap::Args;
use rtflight_launcher::{FlyOptions, FlyReport, Simulator, fly};
use rtflight_link::MavMessage;
use rtflight_runtime::StackArgs;
use std::io::Read;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

/// Options of `rtflight bench mavlink`.
#[derive(Args, Debug, Clone)]
pub struct BenchMavlinkArgs {
    /// Simulated (and wall) seconds of each real-time run.
    #[arg(long, default_value_t = 15.0)]
    pub duration: f64,
    /// Print one JSON object.
    #[arg(long)]
    pub json: bool,
}

/// The vehicle name of run `name` (fixed, so a rerun reuses its iceoryx2 files).
fn vehicle(name: &str) -> String {
    format!("benchmavlink{name}")
}

/// Removes iceoryx2's persistent management files of the benchmark's vehicles.
fn remove_management_files() {
    let prefixes: Vec<String> = [
        "sim", "udp", "pty", "lockice", "lockmav", "boardudp", "boardpty",
    ]
    .iter()
    .map(|n| rtflight_msg::shm_prefix(&vehicle(n)))
    .collect();
    if let Ok(dir) = std::fs::read_dir("/dev/shm") {
        for e in dir.flatten() {
            let name = e.file_name().to_string_lossy().into_owned();
            if name.ends_with("global_mgmt") && prefixes.iter().any(|p| name.starts_with(p)) {
                let _ = std::fs::remove_file(e.path());
            }
        }
    }
}

/// The embedded default with `key = value` lines replaced, written to `dir/name.toml`.
fn config(dir: &Path, name: &str, replace: &[(&str, String)]) -> Result<PathBuf, String> {
    let mut text = String::new();
    let mut section = String::new();
    for line in rtflight_config::DEFAULT_CONFIG.lines() {
        if let Some(rest) = line.trim_start().strip_prefix('[') {
            section = rest.split(']').next().unwrap_or("").to_owned();
        }
        let key = line.split('=').next().unwrap_or("").trim();
        // `[section] key` replaces that section's key only; a bare key, every one.
        let qualified = format!("[{section}] {key}");
        let replaced = if key == "name" {
            Some(format!("name = \"{}\"", vehicle(name)))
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
    let path = dir.join(format!("{name}.toml"));
    std::fs::write(&path, text).map_err(|e| format!("{}: {e}", path.display()))?;
    Ok(path)
}

/// A UDP socket read as a byte stream (one datagram per read).
struct UdpRead(std::net::UdpSocket);

impl Read for UdpRead {
    fn read(&mut self, buf: &mut [u8]) -> std::io::Result<usize> {
        self.0.recv(buf)
    }
}

/// The actuator's core in the embedded default, and another one for the bench's readers: the
/// actuator's frames wake a reader on another core, as the floor's sends do.
const ACTUATOR_CORE: usize = 0;
const READER_CORE: usize = 1;

/// Pins the calling bench thread to `core` when the machine has it (quietly: a one-core
/// machine measures both sides on its one core alike).
fn pin_quietly(core: usize) {
    if let Some(id) = core_affinity::get_core_ids()
        .unwrap_or_default()
        .into_iter()
        .find(|c| c.id == core)
    {
        core_affinity::set_for_current(id);
    }
}

/// Counts HIL_ACTUATOR_CONTROLS per wall second from `source` until stopped.
fn count_frames(
    source: impl Read + Send + 'static,
    stop: Arc<AtomicBool>,
) -> std::thread::JoinHandle<Vec<u64>> {
    std::thread::spawn(move || {
        pin_quietly(READER_CORE);
        let start = Instant::now();
        let mut per_second: Vec<u64> = Vec::new();
        let mut reader = rtflight_link::mavlink::MavlinkReader::new(source);
        while !stop.load(Ordering::Acquire) {
            if let Ok((_, MavMessage::HIL_ACTUATOR_CONTROLS(_))) =
                reader.read_any_message::<MavMessage>()
            {
                let sec = start.elapsed().as_secs() as usize;
                if per_second.len() <= sec {
                    per_second.resize(sec + 1, 0);
                }
                per_second[sec] += 1;
            }
        }
        per_second
    })
}

fn realtime(config: &Path, duration: f64) -> Result<FlyReport, String> {
    let report = fly(&FlyOptions {
        stack: StackArgs {
            config: Some(config.to_path_buf()),
            realtime: true,
            ..StackArgs::default()
        },
        duration: Some(duration),
        quiet: true,
        ..FlyOptions::default()
    })
    .map_err(|e| e.to_string())?;
    if let Some(f) = &report.failure {
        return Err(format!("{}: {f}", config.display()));
    }
    Ok(report)
}

fn actuator_cpu(report: &FlyReport) -> f64 {
    report
        .processes
        .iter()
        .find(|p| p.role.name() == "actuator")
        .and_then(|p| p.exit)
        .map_or(f64::NAN, |e| e.cpu_time_s / report.summary.sim_time_s)
}

/// The kernel's part of the actuator's MAVLink CPU, measured apart: a thread on the actuator's
/// core, paced at `rate_hz` (as the actuator is), sends one `frame`-byte datagram per period
/// over loopback to a reader blocked on the readers' core (as the frame counter is), for
/// `seconds`; the same paced loop without the send is subtracted. On loopback the sender's
/// system call also delivers the datagram and wakes the reader (a cross-core wake-up), so
/// this is what any user-space stack pays per frame here. Returns [ms of CPU per s].
fn send_floor(rate_hz: u64, seconds: f64, frame: usize) -> Result<f64, String> {
    std::thread::spawn(move || {
        pin_quietly(ACTUATOR_CORE);
        send_floor_here(rate_hz, seconds, frame)
    })
    .join()
    .map_err(|_| "the send floor's thread panicked".to_owned())?
}

fn send_floor_here(rate_hz: u64, seconds: f64, frame: usize) -> Result<f64, String> {
    use rtflight_runtime::clock::{monotonic_ns, sleep_until_ns, thread_cpu_time_ns};
    let io = |e: std::io::Error| e.to_string();
    let reader = std::net::UdpSocket::bind("127.0.0.1:0").map_err(io)?;
    reader
        .set_read_timeout(Some(Duration::from_millis(20)))
        .map_err(io)?;
    let to = reader.local_addr().map_err(io)?;
    let stop = Arc::new(AtomicBool::new(false));
    let stopper = stop.clone();
    let drain = std::thread::spawn(move || {
        pin_quietly(READER_CORE);
        let mut buf = [0u8; 512];
        while !stopper.load(Ordering::Acquire) {
            let _ = reader.recv(&mut buf);
        }
    });
    let sender = std::net::UdpSocket::bind("127.0.0.1:0").map_err(io)?;
    sender.connect(to).map_err(io)?;
    let payload = vec![0x5au8; frame];
    let period = 1_000_000_000 / rate_hz.max(1);
    // Rounds of a second each, the two loops taking turns, so both see the same machine.
    let rounds = seconds.ceil().max(1.0) as u64;
    let steps = rate_hz;
    let paced = |send: bool| {
        let (t0, cpu0) = (monotonic_ns(), thread_cpu_time_ns());
        for k in 1..=steps {
            sleep_until_ns(t0 + k * period);
            if send {
                let _ = sender.send(&payload);
            }
        }
        thread_cpu_time_ns() - cpu0
    };
    let (mut idle, mut sending) = (0, 0);
    for _ in 0..rounds {
        idle += paced(false);
        sending += paced(true);
    }
    stop.store(true, Ordering::Release);
    let _ = drain.join();
    Ok(sending.saturating_sub(idle) as f64 / 1e6 / rounds as f64)
}

fn command_to_wire(report: &FlyReport) -> serde_json::Value {
    report.latency["processes"]["actuator"]["metrics"]["wire.command_to_write"].clone()
}

/// Frames per full wall second of the flight: from the first second at full rate (before the
/// launcher's go, and after the flight while the stack stops, the actuator only ticks at
/// 100 Hz) for the flight's whole seconds but the last.
fn steady(per_second: &[u64], flight_s: f64) -> (u64, u64) {
    let first = per_second
        .iter()
        .position(|n| *n >= 390)
        .unwrap_or(per_second.len());
    let last = (first + flight_s as usize)
        .saturating_sub(1)
        .min(per_second.len());
    let body = per_second.get(first..last).unwrap_or(&[]);
    (
        body.iter().copied().min().unwrap_or(0),
        body.iter().copied().max().unwrap_or(0),
    )
}

/// Runs `rtflight bench mavlink`.
pub fn run(args: &BenchMavlinkArgs) -> Result<ExitCode, String> {
    let dir = std::env::temp_dir().join(format!("rtflight-bench-mavlink-{}", std::process::id()));
    std::fs::create_dir_all(&dir).map_err(|e| e.to_string())?;
    let result = measure(args, &dir);
    let _ = std::fs::remove_dir_all(&dir);
    remove_management_files();
    let v = result?;
    if args.json {
        println!("{v}");
    } else {
        let us = |x: &serde_json::Value, k: &str| x[k].as_f64().unwrap_or(f64::NAN);
        println!(
            "MAVLink hardware path ({} s real-time runs):",
            args.duration
        );
        for link in ["udp", "pty"] {
            let l = &v[link];
            if let Some(why) = l["skipped"].as_str() {
                println!("  {link}: skipped ({why})");
                continue;
            }
            let c = &l["command_to_wire"];
            println!(
                "  {link:<4} command → wire p50 {:>7.1} µs  p99 {:>7.1} µs  max {:>8.1} µs   HIL frames/s received {}..{} of 400",
                us(c, "p50_us"),
                us(c, "p99_us"),
                us(c, "max_us"),
                l["frames_per_s_min"],
                l["frames_per_s_max"]
            );
        }
        let b = &v["board"];
        let e = &b["plant_sample_to_actuator"];
        println!(
            "  plant  sample → actuator p50 {:>7.1} µs  p99 {:>7.1} µs (iceoryx2 only, the baseline)",
            us(e, "p50_us"),
            us(e, "p99_us")
        );
        for link in ["udp", "pty"] {
            let l = &b[link];
            if let Some(why) = l["skipped"].as_str() {
                println!("  board {link}: skipped ({why})");
                continue;
            }
            let (e, h) = (&l["sample_to_actuator"], &l["actuator_to_source"]);
            println!(
                "  board {link:<4} sample → actuator p50 {:>7.1} µs  p99 {:>7.1} µs (from the board's sample time), actuator → board source p50 {:>6.1} µs",
                us(e, "p50_us"),
                us(e, "p99_us"),
                us(h, "p50_us")
            );
        }
        println!(
            "  board udp over plant, p50: {:.2}",
            us(b, "udp_over_plant_p50")
        );
        println!(
            "  lockstep paper mission (medians of 3 interleaved runs): iceoryx2 only {:.1}× real time, over the simulator protocol {:.1}× (ratio {:.2})",
            us(&v["lockstep"], "iceoryx2_rtf"),
            us(&v["lockstep"], "mavlink_rtf"),
            us(&v["lockstep"], "ratio")
        );
        let cpu = &v["actuator_cpu"];
        println!(
            "  actuator CPU: {:.2} ms per simulated s with MAVLink outputs, {:.2} ms with the plant only (ratio {:.2})",
            us(cpu, "mavlink_ms_per_s"),
            us(cpu, "sim_ms_per_s"),
            us(cpu, "ratio")
        );
        println!(
            "  actuator CPU like for like: the loopback send alone costs {:.2} ms per s at the same rate; plant only + send {:.2} ms (ratio {:.2})",
            us(cpu, "send_floor_ms_per_s"),
            us(cpu, "sim_ms_per_s") + us(cpu, "send_floor_ms_per_s"),
            us(cpu, "ratio_over_plant_and_send")
        );
    }
    Ok(ExitCode::SUCCESS)
}

fn measure(args: &BenchMavlinkArgs, dir: &Path) -> Result<serde_json::Value, String> {
    let d = args.duration.max(6.0);
    // Baseline: the plant backend.
    let base = realtime(&config(dir, "sim", &[])?, d)?;
    // UDP.
    let socket = std::net::UdpSocket::bind("127.0.0.1:0").map_err(|e| e.to_string())?;
    let port = socket.local_addr().map_err(|e| e.to_string())?.port();
    socket
        .set_read_timeout(Some(Duration::from_millis(20)))
        .map_err(|e| e.to_string())?;
    let hil = |url: String| {
        vec![
            ("backend", "\"mavlink\"".to_owned()),
            ("url", format!("\"{url}\"")),
            ("mirror", "true".to_owned()),
        ]
    };
    let stop = Arc::new(AtomicBool::new(false));
    let counter = count_frames(UdpRead(socket), stop.clone());
    let udp = realtime(
        &config(dir, "udp", &hil(format!("udpout:127.0.0.1:{port}")))?,
        d,
    );
    stop.store(true, Ordering::Release);
    let per_second = counter.join().map_err(|_| "counter thread panicked")?;
    let udp = udp?;
    let (min, max) = steady(&per_second, d);
    let udp_json = serde_json::json!({
        "command_to_wire": command_to_wire(&udp),
        "frames_per_s_min": min, "frames_per_s_max": max, "frames_per_s": per_second,
    });
    // A socat pty pair.
    let (ours, theirs) = (dir.join("ttyB"), dir.join("ttyA"));
    let pty_json = match std::process::Command::new("socat")
        .arg(format!("pty,raw,echo=0,link={}", theirs.display()))
        .arg(format!("pty,raw,echo=0,link={}", ours.display()))
        .spawn()
    {
        Err(e) => serde_json::json!({ "skipped": format!("socat: {e}") }),
        Ok(mut socat) => {
            let deadline = Instant::now() + Duration::from_secs(5);
            while !(ours.exists() && theirs.exists()) && Instant::now() < deadline {
                std::thread::sleep(Duration::from_millis(10));
            }
            let measured = (|| {
                let tty = std::fs::File::open(&theirs).map_err(|e| e.to_string())?;
                let stop = Arc::new(AtomicBool::new(false));
                let stopper = stop.clone();
                let counter = count_frames(tty, stop);
                let pty = realtime(
                    &config(
                        dir,
                        "pty",
                        &hil(format!("serial:{}:921600", ours.display())),
                    )?,
                    d,
                );
                stopper.store(true, Ordering::Release);
                // The reader blocks on the pty: closing socat ends it.
                let _ = socat.kill();
                let per_second = counter.join().map_err(|_| "counter thread panicked")?;
                let pty = pty?;
                let (min, max) = steady(&per_second, d);
                Ok::<_, String>(serde_json::json!({
                    "command_to_wire": command_to_wire(&pty),
                    "frames_per_s_min": min, "frames_per_s_max": max, "frames_per_s": per_second,
                }))
            })();
            let _ = socat.kill();
            let _ = socat.wait();
            measured?
        }
    };
    // The board source: the plant playing a PX4 board, over UDP and over a pty at 921600,
    // in real time like the baseline; sample → actuator output from the board's sample time.
    let board = |name: &str, url: String, serve: String| -> Result<serde_json::Value, String> {
        let path = config(
            dir,
            name,
            &[
                ("profile", "\"companion\"".to_owned()),
                ("source", "\"board\"".to_owned()),
                ("[sensors.board] url", format!("\"{url}\"")),
                ("[sensors.board] serve", format!("\"{serve}\"")),
                ("backend", "\"mavlink\"".to_owned()),
            ],
        )?;
        let r = fly(&FlyOptions {
            stack: StackArgs {
                config: Some(path),
                realtime: true,
                ..StackArgs::default()
            },
            duration: Some(d),
            quiet: true,
            simulator: Some(Simulator::Board),
            ..FlyOptions::default()
        })
        .map_err(|e| e.to_string())?;
        if let Some(f) = &r.failure {
            return Err(format!("{name}: {f}"));
        }
        Ok(serde_json::json!({
            "sample_to_actuator": r.latency["end_to_end"]["e2e.imu_to_actuator"].clone(),
            "actuator_to_source": r.latency["processes"]["plant"]["metrics"]["hop.actuator_outputs"].clone(),
        }))
    };
    let board_port = std::net::UdpSocket::bind("127.0.0.1:0")
        .and_then(|s| s.local_addr())
        .map_err(|e| e.to_string())?
        .port();
    let board_udp = board(
        "boardudp",
        format!("udpout:127.0.0.1:{board_port}"),
        format!("udpin:127.0.0.1:{board_port}"),
    )?;
    let (board_a, board_b) = (dir.join("boardA"), dir.join("boardB"));
    let board_pty = match std::process::Command::new("socat")
        .arg(format!("pty,raw,echo=0,link={}", board_a.display()))
        .arg(format!("pty,raw,echo=0,link={}", board_b.display()))
        .spawn()
    {
        Err(e) => serde_json::json!({ "skipped": format!("socat: {e}") }),
        Ok(mut socat) => {
            let deadline = Instant::now() + Duration::from_secs(5);
            while !(board_a.exists() && board_b.exists()) && Instant::now() < deadline {
                std::thread::sleep(Duration::from_millis(10));
            }
            let measured = board(
                "boardpty",
                format!("serial:{}:921600", board_a.display()),
                format!("serial:{}:921600", board_b.display()),
            );
            let _ = socat.kill();
            let _ = socat.wait();
            measured?
        }
    };
    let plant_e2e = base.latency["end_to_end"]["e2e.imu_to_actuator"].clone();
    let p50 = |v: &serde_json::Value| v["p50_us"].as_f64().unwrap_or(f64::NAN);
    let board_json = serde_json::json!({
        "udp": board_udp,
        "pty": board_pty,
        "plant_sample_to_actuator": plant_e2e,
        "udp_over_plant_p50": p50(&board_udp["sample_to_actuator"]) / p50(&plant_e2e),
    });
    // Lockstep, the paper mission: iceoryx2 only, then over the simulator protocol.
    let mission = dir.join("paper.toml");
    std::fs::write(&mission, include_str!("../config/missions/paper.toml"))
        .map_err(|e| e.to_string())?;
    let port = std::net::TcpListener::bind("127.0.0.1:0")
        .and_then(|l| l.local_addr())
        .map_err(|e| e.to_string())?
        .port();
    let lockstep = |name: &str, simulator: Simulator| -> Result<f64, String> {
        let path = config(
            dir,
            name,
            &[
                ("connect", format!("\"tcpout:127.0.0.1:{port}\"")),
                ("serve", format!("\"tcpin:127.0.0.1:{port}\"")),
            ],
        )?;
        let r = fly(&FlyOptions {
            stack: StackArgs {
                config: Some(path),
                mission: Some(mission.clone()),
                ..StackArgs::default()
            },
            quiet: true,
            simulator: Some(simulator),
            ..FlyOptions::default()
        })
        .map_err(|e| e.to_string())?;
        if !r.summary.completed {
            return Err(format!(
                "{name}: the paper mission did not complete: {:?}",
                r.failure
            ));
        }
        Ok(r.summary.sim_time_s / r.summary.wall_time_s)
    };
    // Three pairs, interleaved, and each side's median: a lockstep run lasts a few seconds,
    // and on a shared machine one run's speed varies by a third.
    let (mut ice, mut mav) = (Vec::new(), Vec::new());
    for _ in 0..3 {
        ice.push(lockstep("lockice", Simulator::Plant)?);
        mav.push(lockstep("lockmav", Simulator::Mavlink)?);
    }
    let median = |v: &mut Vec<f64>| {
        v.sort_by(f64::total_cmp);
        v[v.len() / 2]
    };
    let (iceoryx2_rtf, mavlink_rtf) = (median(&mut ice), median(&mut mav));
    let (cpu_mav, cpu_sim) = (actuator_cpu(&udp), actuator_cpu(&base));
    // HIL_ACTUATOR_CONTROLS in MAVLink 2: 81 payload bytes, 10 of header, 2 of checksum.
    let rate = udp_json["frames_per_s_max"].as_u64().unwrap_or(400);
    let floor_ms = send_floor(rate, 5.0, 93)?;
    Ok(serde_json::json!({
        "duration_s": d,
        "udp": udp_json,
        "pty": pty_json,
        "board": board_json,
        "lockstep": {
            "iceoryx2_rtf": iceoryx2_rtf, "mavlink_rtf": mavlink_rtf,
            "ratio": mavlink_rtf / iceoryx2_rtf,
            "iceoryx2_runs": ice, "mavlink_runs": mav,
        },
        "actuator_cpu": {
            "mavlink_ms_per_s": cpu_mav * 1e3, "sim_ms_per_s": cpu_sim * 1e3,
            "ratio": cpu_mav / cpu_sim,
            "send_floor_ms_per_s": floor_ms,
            "ratio_over_plant_and_send": cpu_mav * 1e3 / (cpu_sim * 1e3 + floor_ms),
        },
    }))
}
