//! `rtflight bench stack`: the multi-process lockstep stack beside the in-process reference and
//! a raw iceoryx2 ring, in the same run on the same machine: real-time factors, their ratio,
//! the CPU time each process used per simulated second, and the stack's CPU per step against
//! the lap of a ring with as many hops as a lockstep step takes.

use clap::{Args, Subcommand};
use rtflight_launcher::{FlyOptions, FlyReport, fly};
use rtflight_laws::sim::ReferenceSim;
use rtflight_runtime::StackArgs;
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::{Duration, Instant};

/// Hops of one lockstep step at its busiest (the actuator's steps): plant → estimator →
/// attitude → mixer → actuator → plant.
pub const LOCKSTEP_HOPS: usize = crate::latency::CHAIN_HOPS + 1;

/// `rtflight bench` subcommands.
#[derive(Subcommand, Debug, Clone)]
pub enum BenchCommand {
    /// Lockstep multi-process stack vs the in-process reference.
    Stack(BenchStackArgs),
    /// Loop jitter and latency of the real-time stack beside cyclictest and raw iceoryx2.
    Latency(crate::latency::LatencyArgs),
    /// The MAVLink hardware path: command → wire over UDP and a pty, HIL frame rate, lockstep
    /// over the simulator protocol, the actuator's CPU.
    Mavlink(crate::bench_mavlink::BenchMavlinkArgs),
    /// The long run: a real-time flight repeating its mission for --duration, sampling every
    /// process (memory, descriptors, CPU, /dev/shm, overruns, e2e p99 per minute), with
    /// kills if asked.
    Soak(crate::bench_soak::BenchSoakArgs),
    /// What an active standby costs: the same real-time flight without and with a standby
    /// for each control role, in one run — CPU per role and end-to-end latency.
    Standby(crate::bench_standby::BenchStandbyArgs),
}

/// Options of `rtflight bench stack`.
#[derive(Args, Debug, Clone)]
pub struct BenchStackArgs {
    /// Configuration file (default: embedded).
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Mission file (default: the embedded survey mission).
    #[arg(long)]
    pub mission: Option<PathBuf>,
    /// Runs of each (the median is reported).
    #[arg(long, default_value_t = 3)]
    pub runs: usize,
    /// Print one JSON object.
    #[arg(long)]
    pub json: bool,
}

/// Runs a benchmark.
pub fn run(command: &BenchCommand) -> Result<ExitCode, String> {
    match command {
        BenchCommand::Stack(args) => stack(args),
        BenchCommand::Latency(args) => crate::latency::run(args),
        BenchCommand::Mavlink(args) => crate::bench_mavlink::run(args),
        BenchCommand::Soak(args) => crate::bench_soak::run(args),
        BenchCommand::Standby(args) => crate::bench_standby::run(args),
    }
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v.get(v.len() / 2).copied().unwrap_or(f64::NAN)
}

/// Simulated time of the short flight whose CPU is taken out of the whole one's: start-up
/// (node, services, `mlockall`) and shut-down cost some 30 ms of CPU per process, about
/// 4 µs per step of the survey, which a per-step figure should not carry (the in-process
/// reference is timed without its construction either).
const STARTUP_FLIGHT_S: f64 = 0.25;

/// One lockstep flight of the bench's mission, cut at `duration` [s] if given.
fn fly_lockstep(args: &BenchStackArgs, duration: Option<f64>) -> Result<FlyReport, String> {
    fly(&FlyOptions {
        stack: StackArgs {
            config: args.config.clone(),
            mission: args.mission.clone(),
            ..StackArgs::default()
        },
        quiet: true,
        duration,
        ..FlyOptions::default()
    })
    .map_err(|e| e.to_string())
}

/// CPU time of every process of a flight [s].
fn total_cpu_s(report: &FlyReport) -> f64 {
    report
        .processes
        .iter()
        .filter_map(|p| p.exit.map(|e| e.cpu_time_s))
        .sum()
}

/// Context switches of every process of a flight.
fn total_context_switches(report: &FlyReport) -> f64 {
    report
        .processes
        .iter()
        .filter_map(|p| p.exit.map(|e| e.context_switches as f64))
        .sum()
}

fn stack(args: &BenchStackArgs) -> Result<ExitCode, String> {
    let (config, mission) = crate::sim::load(args.config.as_deref(), args.mission.as_deref())?;
    let params = config.stack_params(&mission).map_err(|e| e.to_string())?;
    let runs = args.runs.max(1);
    let physics_hz = params.schedule.rates().physics_hz;
    let mut in_process = Vec::new();
    let mut sim_time = 0.0;
    for _ in 0..runs {
        let mut sim = ReferenceSim::new(&params).map_err(|e| e.to_string())?;
        let start = Instant::now();
        let mut steps = 0u64;
        while !sim.status().is_some_and(|s| s.mission_completed) && steps < 800 * 600 {
            sim.step();
            steps += 1;
        }
        sim_time = steps as f64 * params.schedule.step_period_ns() as f64 * 1e-9;
        in_process.push(sim_time / start.elapsed().as_secs_f64());
    }
    let mut multi = Vec::new();
    let mut per_process: Vec<(String, Vec<f64>)> = Vec::new();
    let mut steady_per_step = Vec::new();
    let mut switches_per_step = Vec::new();
    for _ in 0..runs {
        let report = fly_lockstep(args, None)?;
        if !report.summary.completed {
            return Err(format!(
                "the multi-process run did not complete: {:?}",
                report.failure
            ));
        }
        multi.push(report.summary.sim_time_s / report.summary.wall_time_s);
        for p in &report.processes {
            let cpu = p
                .exit
                .map_or(f64::NAN, |e| e.cpu_time_s / report.summary.sim_time_s);
            match per_process.iter_mut().find(|(r, _)| r == p.role.name()) {
                Some((_, v)) => v.push(cpu),
                None => per_process.push((p.role.name().to_owned(), vec![cpu])),
            }
        }
        // The same flight cut short: what start-up and shut-down cost, to take out.
        let short = fly_lockstep(args, Some(STARTUP_FLIGHT_S))?;
        let steps = |r: &FlyReport| r.summary.sim_time_s * f64::from(physics_hz);
        let extra_steps = steps(&report) - steps(&short);
        if extra_steps > 0.0 {
            steady_per_step.push((total_cpu_s(&report) - total_cpu_s(&short)) / extra_steps * 1e6);
            switches_per_step.push(
                (total_context_switches(&report) - total_context_switches(&short)) / extra_steps,
            );
        }
    }
    let (rtf_in, rtf_multi) = (median(in_process.clone()), median(multi.clone()));
    let cpu: Vec<(String, f64)> = per_process
        .into_iter()
        .map(|(r, v)| (r, median(v)))
        .collect();
    let total_cpu: f64 = cpu.iter().map(|(_, c)| c).sum();
    // The raw ring, placed as the lockstep chain is: on the chain's core, at SCHED_OTHER
    // (lockstep takes no priority, see `Process`) or at `[runtime] lockstep_priority`; and
    // once more at the chain's real-time priority, for reference.
    let chain = config.placement(rtflight_laws::schedule::Role::Attitude);
    let lockstep_priority = u8::try_from(config.runtime.lockstep_priority).unwrap_or(0);
    let ring_at = |priority: u8| {
        crate::bench_nodes::iceoryx_ring(&crate::bench_nodes::RingConfig {
            nodes: LOCKSTEP_HOPS,
            core: chain.core,
            priority,
            duration: Duration::from_secs(3),
            pace: None,
        })
    };
    let ring = ring_at(lockstep_priority)?;
    let ring_fifo = ring_at(chain.priority)?;
    let lap_fifo_p50_us = rtflight_launcher::report::Percentiles::of(&ring_fifo.lap).p50;
    let lap_p50_us = rtflight_launcher::report::Percentiles::of(&ring.lap).p50;
    let steps_per_sim_s = f64::from(physics_hz);
    let cpu_per_step_with_startup_us = total_cpu / steps_per_sim_s * 1e6;
    let cpu_per_step_us = median(steady_per_step);
    let step_over_lap = cpu_per_step_us / lap_p50_us;
    let switches_per_step = median(switches_per_step);
    let ring_switches_per_lap = ring.context_switches_per_lap.unwrap_or(f64::NAN);
    if args.json {
        let mut m = serde_json::Map::new();
        m.insert("mission".into(), mission.name.clone().into());
        m.insert("sim_time_s".into(), sim_time.into());
        m.insert("runs".into(), runs.into());
        m.insert("in_process_real_time_factor".into(), rtf_in.into());
        m.insert("multi_process_real_time_factor".into(), rtf_multi.into());
        m.insert(
            "ratio_in_process_to_multi_process".into(),
            (rtf_in / rtf_multi).into(),
        );
        let per: serde_json::Map<String, serde_json::Value> =
            cpu.iter().map(|(r, c)| (r.clone(), (*c).into())).collect();
        m.insert("cpu_s_per_sim_s".into(), per.into());
        m.insert("total_cpu_s_per_sim_s".into(), total_cpu.into());
        m.insert("lockstep_cpu_per_step_us".into(), cpu_per_step_us.into());
        m.insert(
            "lockstep_cpu_per_step_with_startup_us".into(),
            cpu_per_step_with_startup_us.into(),
        );
        m.insert("ring_hops".into(), LOCKSTEP_HOPS.into());
        m.insert("ring_lap_p50_us".into(), lap_p50_us.into());
        m.insert("ring_priority".into(), lockstep_priority.into());
        m.insert("ring_fifo_priority".into(), chain.priority.into());
        m.insert("ring_fifo_lap_p50_us".into(), lap_fifo_p50_us.into());
        m.insert("lockstep_step_over_ring_lap".into(), step_over_lap.into());
        m.insert(
            "lockstep_context_switches_per_step".into(),
            switches_per_step.into(),
        );
        m.insert(
            "ring_context_switches_per_lap".into(),
            ring_switches_per_lap.into(),
        );
        println!("{}", serde_json::Value::Object(m));
    } else {
        println!(
            "mission {} ({sim_time:.1} s simulated), median of {runs} runs each:",
            mission.name
        );
        println!("  in-process reference      {rtf_in:>9.1}× real time");
        println!(
            "  multi-process lockstep    {rtf_multi:>9.1}× real time   (in-process / multi-process = {:.1})",
            rtf_in / rtf_multi
        );
        println!("  CPU time per simulated second, multi-process lockstep:");
        for (r, c) in &cpu {
            println!("    {r:<10} {:>8.1} ms/s", c * 1e3);
        }
        println!("    {:<10} {:>8.1} ms/s", "total", total_cpu * 1e3);
        println!(
            "  CPU per lockstep step {cpu_per_step_us:.1} µs once flying ({cpu_per_step_with_startup_us:.1} µs with start-up and shut-down); raw iceoryx2 {LOCKSTEP_HOPS}-hop ring lap p50 {lap_p50_us:.1} µs at {}, as lockstep runs (step / lap = {step_over_lap:.2}); {lap_fifo_p50_us:.1} µs at SCHED_FIFO {}",
            if lockstep_priority == 0 {
                "SCHED_OTHER".to_owned()
            } else {
                format!("SCHED_FIFO {lockstep_priority}")
            },
            chain.priority
        );
        println!(
            "  context switches per lockstep step {switches_per_step:.2} once flying; ring {ring_switches_per_lap:.2} per lap (counts: what a noisy machine does not blur)"
        );
    }
    Ok(ExitCode::SUCCESS)
}
