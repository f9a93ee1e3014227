//! `rtflight bench latency`: in one invocation on the same machine, (1) a cyclictest baseline
//! at the stack's fastest loop (1250 µs, the plant's priority, its core) — or a built-in
//! equivalent when cyclictest is absent, labelled so; (2) raw iceoryx2 baselines with the
//! stack's placement: a one-hop event ping-pong and a ring with as many hops as the stack's
//! IMU → actuator chain, plus the floor (a futex ping-pong), each back to back and paced at
//! the physics rate so each lap starts from an idle core as the stack's chain does, and a UDP
//! loopback hop; (3) the stack itself in real-time mode; (4) with `--load`, all of it again
//! under stress-ng CPU and memory load. Prints each figure and the ratios that matter, each
//! against a baseline under the same pacing: the stack's hops and chain (paced by the plant)
//! against the paced baselines, back-to-back figures against back-to-back ones.

use crate::bench_nodes::{self, RingConfig};
use clap::Args;
use hdrhistogram::Histogram;
use rtflight_launcher::report::Percentiles;
use rtflight_launcher::{FlyOptions, fly};
use rtflight_runtime::StackArgs;
use rtflight_runtime::telemetry::new_histogram;
use std::path::PathBuf;
use std::process::{Command, ExitCode, Stdio};
use std::time::{Duration, Instant};

/// Hops of the stack's IMU → actuator chain: plant → estimator → attitude → mixer → actuator.
pub const CHAIN_HOPS: usize = 4;

/// Options of `rtflight bench latency`.
#[derive(Args, Debug, Clone)]
pub struct LatencyArgs {
    /// Seconds per phase (cyclictest, each baseline, the stack).
    #[arg(long, default_value_t = 30.0)]
    pub duration: f64,
    /// Repeat everything under stress-ng CPU and memory load.
    #[arg(long)]
    pub load: bool,
    /// Print one JSON object.
    #[arg(long)]
    pub json: bool,
    /// Configuration of the stack (placement and priorities come from it).
    #[arg(long)]
    pub config: Option<PathBuf>,
}

struct Progress(Option<indicatif::ProgressBar>);

impl Progress {
    fn new(steps: u64, quiet: bool) -> Self {
        use std::io::IsTerminal;
        Self((!quiet && std::io::stderr().is_terminal()).then(|| {
            let bar = indicatif::ProgressBar::new(steps);
            if let Ok(style) = indicatif::ProgressStyle::with_template("{bar:30} {pos}/{len} {msg}")
            {
                bar.set_style(style);
            }
            bar
        }))
    }
    fn phase(&self, what: &str) {
        match &self.0 {
            Some(bar) => {
                bar.set_message(what.to_owned());
                bar.inc(1);
            }
            None => eprintln!("bench latency: {what}"),
        }
    }
    fn finish(&self) {
        if let Some(bar) = &self.0 {
            bar.finish_and_clear();
        }
    }
}

fn p_json(h: &Histogram<u64>) -> serde_json::Value {
    Percentiles::of(h).to_json()
}

/// One round of every measurement.
fn round(
    args: &LatencyArgs,
    config: &rtflight_config::Config,
    progress: &Progress,
    label: &str,
) -> Result<serde_json::Value, String> {
    let plant = config.placement(rtflight_laws::schedule::Role::Plant);
    let chain = config.placement(rtflight_laws::schedule::Role::Attitude);
    let interval_us = 1_000_000 / u64::from(config.schedule.physics_hz);
    progress.phase(&format!("{label}cyclictest"));
    let (tool, cyclic) = cyclictest(args.duration, interval_us, plant.priority, plant.core)?;
    let ring = |n| RingConfig {
        nodes: n,
        core: chain.core,
        priority: chain.priority,
        duration: Duration::from_secs_f64(args.duration),
        pace: None,
    };
    let period = Duration::from_micros(interval_us);
    progress.phase(&format!("{label}iceoryx2 ping-pong"));
    let ping = bench_nodes::iceoryx_ring(&ring(2))?;
    progress.phase(&format!(
        "{label}iceoryx2 ping-pong, paced at the physics rate"
    ));
    let ping_paced = bench_nodes::iceoryx_ring(&RingConfig {
        pace: Some(period),
        ..ring(2)
    })?;
    progress.phase(&format!("{label}iceoryx2 {CHAIN_HOPS}-hop ring"));
    let lap = bench_nodes::iceoryx_ring(&ring(CHAIN_HOPS))?;
    progress.phase(&format!(
        "{label}iceoryx2 {CHAIN_HOPS}-hop ring, paced at the physics rate"
    ));
    let paced = bench_nodes::iceoryx_ring(&RingConfig {
        pace: Some(period),
        ..ring(CHAIN_HOPS)
    })?;
    progress.phase(&format!("{label}UDP loopback"));
    let udp = bench_nodes::udp_ping_pong(&ring(2))?;
    progress.phase(&format!("{label}futex floor"));
    let futex = bench_nodes::futex_ping_pong(&ring(2))?;
    progress.phase(&format!("{label}futex floor, paced at the physics rate"));
    let futex_paced = bench_nodes::futex_ping_pong(&RingConfig {
        pace: Some(period),
        ..ring(2)
    })?;
    progress.phase(&format!("{label}the stack, real time"));
    let stack = fly(&FlyOptions {
        stack: StackArgs {
            config: args.config.clone(),
            realtime: true,
            ..StackArgs::default()
        },
        duration: Some(args.duration),
        quiet: true,
        ..FlyOptions::default()
    })
    .map_err(|e| e.to_string())?;
    let latency = &stack.latency;
    let metric = |role: &str, name: &str| latency["processes"][role]["metrics"][name].clone();
    let num = |v: &serde_json::Value, key: &str| v[key].as_f64().unwrap_or(f64::NAN);
    let plant_jitter = metric("plant", "jitter.late");
    let e2e = latency["end_to_end"]["e2e.imu_to_actuator"].clone();
    let stack_hop = metric("attitude", "hop.angular_velocity");
    let ping_one_way = Percentiles::of(&ping.one_way);
    let paced_one_way = Percentiles::of(&ping_paced.one_way);
    let cyclic_p = Percentiles::of(&cyclic);
    let lap_p = Percentiles::of(&lap.lap);
    let paced_p = Percentiles::of(&paced.lap);
    let floor_p50 = Percentiles::of(&futex.one_way).p50;
    let paced_floor_p50 = Percentiles::of(&futex_paced.one_way).p50;
    // Every ratio compares like with like: the stack (paced by the plant's deadline) with the
    // paced baselines and cyclictest (paced at the same interval), back-to-back figures with
    // back-to-back ones.
    let ratios = serde_json::json!({
        "stack_plant_jitter_p99_over_cyclictest_p99": num(&plant_jitter, "p99_us") / cyclic_p.p99,
        "stack_e2e_p99_over_paced_ring_p99": num(&e2e, "p99_us") / paced_p.p99,
        "stack_e2e_p50_over_paced_ring_p50": num(&e2e, "p50_us") / paced_p.p50,
        "framework_overhead_per_hop_over_paced_hop_p50_us": num(&stack_hop, "p50_us") - paced_one_way.p50,
        "stack_hop_over_paced_futex_floor_p50": num(&stack_hop, "p50_us") / paced_floor_p50,
        "iceoryx2_paced_hop_over_paced_futex_floor_p50": paced_one_way.p50 / paced_floor_p50,
        "iceoryx2_hop_over_futex_floor_p50": ping_one_way.p50 / floor_p50,
        "udp_over_iceoryx2_one_way_p50": Percentiles::of(&udp.one_way).p50 / ping_one_way.p50,
        "paced_futex_floor_over_back_to_back_p50": paced_floor_p50 / floor_p50,
    });
    Ok(serde_json::json!({
        "cyclictest": { "tool": tool, "interval_us": interval_us, "priority": plant.priority, "latency": p_json(&cyclic) },
        "iceoryx2_ping_pong": { "one_way": p_json(&ping.one_way), "round_trips": ping.one_way.len() },
        "iceoryx2_ping_pong_paced": { "period_us": interval_us, "one_way": p_json(&ping_paced.one_way), "round_trips": ping_paced.one_way.len() },
        "iceoryx2_ring": { "hops": CHAIN_HOPS, "lap": p_json(&lap.lap), "per_hop_p50_us": lap_p.p50 / CHAIN_HOPS as f64 },
        "iceoryx2_ring_paced": { "hops": CHAIN_HOPS, "period_us": interval_us, "lap": p_json(&paced.lap), "laps": paced.lap.len() },
        "udp_loopback": { "one_way": p_json(&udp.one_way), "round_trips": udp.one_way.len() },
        "futex_floor": { "one_way": p_json(&futex.one_way), "round_trips": futex.one_way.len() },
        "futex_floor_paced": { "period_us": interval_us, "one_way": p_json(&futex_paced.one_way), "round_trips": futex_paced.one_way.len() },
        "stack": {
            "completed_flight": stack.summary.completed, "sim_time_s": stack.summary.sim_time_s,
            "plant_timer_jitter": plant_jitter, "attitude_period_jitter": metric("attitude", "jitter.late"),
            "attitude_compute": metric("attitude", "compute"), "hop_estimator_to_attitude": stack_hop,
            "end_to_end": latency["end_to_end"].clone(),
            "missed_deadlines": latency["processes"]["plant"]["missed_deadlines"].clone(),
        },
        "ratios": ratios,
    }))
}

/// Runs the benchmark.
pub fn run(args: &LatencyArgs) -> Result<ExitCode, String> {
    let (config, _) = crate::sim::load(args.config.as_deref(), None)?;
    let phases = if args.load { 18 } else { 9 };
    let progress = Progress::new(phases, args.json);
    let idle = round(args, &config, &progress, "")?;
    let loaded = if args.load {
        let mut stress = Command::new("stress-ng")
            .args(["--cpu", "2", "--vm", "1", "--vm-bytes", "256M", "--quiet"])
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .map_err(|e| format!("--load needs stress-ng (apt-get install stress-ng): {e}"))?;
        let r = round(args, &config, &progress, "under load: ");
        let _ = stress.kill();
        let _ = stress.wait();
        Some(r?)
    } else {
        None
    };
    progress.finish();
    let out = serde_json::json!({
        "duration_s": args.duration,
        "machine": machine(),
        "idle": idle,
        "load": loaded.unwrap_or(serde_json::Value::Null),
    });
    if args.json {
        println!("{out}");
    } else {
        print_round("idle machine", &out["idle"]);
        if args.load {
            print_round("under stress-ng --cpu 2 --vm 1", &out["load"]);
        }
    }
    Ok(ExitCode::SUCCESS)
}

fn machine() -> serde_json::Value {
    let cpus = std::thread::available_parallelism().map_or(0, |n| n.get());
    let kernel = std::fs::read_to_string("/proc/sys/kernel/osrelease")
        .unwrap_or_default()
        .trim()
        .to_owned();
    serde_json::json!({ "cpus": cpus, "kernel": kernel })
}

fn print_round(title: &str, r: &serde_json::Value) {
    println!("== {title} ==");
    println!(
        "{:<44} {:>9} {:>9} {:>9} {:>9} {:>9} {:>9}",
        "[µs]", "min", "p50", "p90", "p99", "p99.9", "max"
    );
    let row = |name: &str, v: &serde_json::Value| {
        let f = |k: &str| v[k].as_f64().unwrap_or(f64::NAN);
        println!(
            "{name:<44} {:>9.1} {:>9.1} {:>9.1} {:>9.1} {:>9.1} {:>9.1}",
            f("min_us"),
            f("p50_us"),
            f("p90_us"),
            f("p99_us"),
            f("p99_9_us"),
            f("max_us")
        );
    };
    row(
        &format!(
            "cyclictest wake latency ({})",
            r["cyclictest"]["tool"].as_str().unwrap_or("?")
        ),
        &r["cyclictest"]["latency"],
    );
    row(
        "iceoryx2 event hop, one way",
        &r["iceoryx2_ping_pong"]["one_way"],
    );
    row(
        "iceoryx2 event hop, one way, paced",
        &r["iceoryx2_ping_pong_paced"]["one_way"],
    );
    row(
        &format!("iceoryx2 {CHAIN_HOPS}-hop ring, lap"),
        &r["iceoryx2_ring"]["lap"],
    );
    row(
        &format!("iceoryx2 {CHAIN_HOPS}-hop ring, lap, paced"),
        &r["iceoryx2_ring_paced"]["lap"],
    );
    row("UDP loopback hop, one way", &r["udp_loopback"]["one_way"]);
    row(
        "futex wake-up, one way (the floor)",
        &r["futex_floor"]["one_way"],
    );
    row(
        "futex wake-up, one way, paced (the floor)",
        &r["futex_floor_paced"]["one_way"],
    );
    row(
        "stack: plant timer lateness (800 Hz)",
        &r["stack"]["plant_timer_jitter"],
    );
    row(
        "stack: attitude loop period jitter",
        &r["stack"]["attitude_period_jitter"],
    );
    row(
        "stack: hop estimator → attitude",
        &r["stack"]["hop_estimator_to_attitude"],
    );
    row(
        "stack: end to end IMU → actuator",
        &r["stack"]["end_to_end"]["e2e.imu_to_actuator"],
    );
    let q = &r["ratios"];
    let ratio = |key: &str| q[key].as_f64().unwrap_or(f64::NAN);
    println!("ratios, each against a baseline under the same pacing:");
    println!(
        "  stack timer jitter p99 / cyclictest p99 (both every {} µs) = {:.2}",
        r["cyclictest"]["interval_us"],
        ratio("stack_plant_jitter_p99_over_cyclictest_p99"),
    );
    println!(
        "  paced at the physics rate (each lap from an idle core, as the stack's chain): stack e2e / {CHAIN_HOPS}-hop ring p99 = {:.2}, p50 = {:.2}; stack hop − event hop (p50) = {:.1} µs",
        ratio("stack_e2e_p99_over_paced_ring_p99"),
        ratio("stack_e2e_p50_over_paced_ring_p50"),
        ratio("framework_overhead_per_hop_over_paced_hop_p50_us"),
    );
    println!(
        "  over the paced futex floor (p50): stack hop estimator → attitude {:.2}×, iceoryx2 event hop {:.2}×",
        ratio("stack_hop_over_paced_futex_floor_p50"),
        ratio("iceoryx2_paced_hop_over_paced_futex_floor_p50"),
    );
    println!(
        "  back to back: iceoryx2 event hop / futex floor (p50) = {:.2}×; UDP / iceoryx2 hop (p50) = {:.2}×",
        ratio("iceoryx2_hop_over_futex_floor_p50"),
        ratio("udp_over_iceoryx2_one_way_p50"),
    );
    println!(
        "  what an idle period costs a wake-up on this machine: paced / back-to-back futex floor (p50) = {:.2}×",
        ratio("paced_futex_floor_over_back_to_back_p50"),
    );
}

/// cyclictest when installed (its histogram parsed into an HdrHistogram), else the built-in
/// equivalent; returns the tool label and the wake-latency histogram [ns].
pub fn cyclictest(
    duration: f64,
    interval_us: u64,
    priority: u8,
    core: Option<usize>,
) -> Result<(String, Histogram<u64>), String> {
    let seconds = duration.ceil().max(1.0) as u64;
    let mut cmd = Command::new("cyclictest");
    cmd.args([
        "-m",
        "-q",
        "-h",
        "100000",
        "-i",
        &interval_us.to_string(),
        "-D",
        &format!("{seconds}s"),
    ]);
    if priority > 0 {
        cmd.args(["-p", &priority.to_string()]);
    }
    if let Some(c) = core {
        cmd.arg(format!("-a{c}"));
    }
    match cmd.output() {
        Ok(out) if out.status.success() => {
            let version = Command::new("cyclictest")
                .arg("--help")
                .output()
                .ok()
                .and_then(|o| {
                    String::from_utf8_lossy(&o.stdout)
                        .lines()
                        .next()
                        .map(str::to_owned)
                })
                .unwrap_or_else(|| "cyclictest".to_owned());
            Ok((
                version.trim().to_owned(),
                parse_cyclictest(&String::from_utf8_lossy(&out.stdout))?,
            ))
        }
        _ => Ok((
            "built-in (cyclictest not installed)".to_owned(),
            builtin_cyclictest(duration, interval_us, priority, core),
        )),
    }
}

/// Parses cyclictest's `-h` histogram (µs buckets, one line each, overflows counted at the
/// reported maximum).
pub fn parse_cyclictest(text: &str) -> Result<Histogram<u64>, String> {
    let mut h = new_histogram();
    let mut max_us = 0u64;
    let mut overflows = 0u64;
    for line in text.lines() {
        if let Some(rest) = line.strip_prefix("# Max Latencies:") {
            max_us = rest
                .split_whitespace()
                .filter_map(|v| v.parse().ok())
                .max()
                .unwrap_or(0);
        } else if let Some(rest) = line.strip_prefix("# Histogram Overflows:") {
            overflows = rest
                .split_whitespace()
                .filter_map(|v| v.parse::<u64>().ok())
                .sum();
        } else if !line.starts_with('#') {
            let mut f = line.split_whitespace();
            if let (Some(us), Some(count)) = (
                f.next().and_then(|v| v.parse::<u64>().ok()),
                f.next().and_then(|v| v.parse::<u64>().ok()),
            ) && count > 0
            {
                h.saturating_record_n(us.max(1) * 1000, count);
            }
        }
    }
    if overflows > 0 {
        h.saturating_record_n(max_us * 1000, overflows);
    }
    if h.is_empty() {
        return Err("cyclictest printed no histogram".to_owned());
    }
    Ok(h)
}

/// cyclictest's measurement done here: a SCHED_FIFO thread on `core` sleeping to absolute
/// deadlines every `interval_us` and recording how late it woke (missed cycles skipped).
pub fn builtin_cyclictest(
    duration: f64,
    interval_us: u64,
    priority: u8,
    core: Option<usize>,
) -> Histogram<u64> {
    let handle = std::thread::spawn(move || {
        let placement = rtflight_config::Placement {
            core,
            priority,
            busy_poll: false,
        };
        rtflight_runtime::realtime::apply("rtflight bench latency", &placement, false);
        let mut h = new_histogram();
        let period = interval_us * 1000;
        let end = Instant::now() + Duration::from_secs_f64(duration);
        let mut deadline = rtflight_runtime::clock::monotonic_ns() + period;
        while Instant::now() < end {
            rtflight_runtime::clock::sleep_until_ns(deadline);
            let now = rtflight_runtime::clock::monotonic_ns();
            h.saturating_record(now.saturating_sub(deadline).max(1));
            deadline += period;
            while deadline < now {
                deadline += period;
            }
        }
        h
    });
    handle.join().unwrap_or_else(|_| new_histogram())
}
