//! `rtflight top`: a live view of a running stack, refreshed every second, in the spirit of
//! `dora top` and PX4's `uorb top` — per process: loop rate, jitter p99, compute p99, CPU,
//! missed deadlines, stale inputs (jitter and compute over the last interval).

use clap::Args;
use hdrhistogram::Histogram;
use rtflight_laws::schedule::Role;
use rtflight_msg as msg;
use rtflight_msg::ProcessStatus;
use rtflight_runtime::telemetry::{Telemetry, decode};
use rtflight_runtime::{Input, InputPort};
use std::io::IsTerminal;
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::{Duration, Instant};

/// Options of `rtflight top`.
#[derive(Args, Debug, Clone)]
pub struct TopArgs {
    /// Configuration of the stack to watch (its [vehicle] name selects the stack).
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Vehicle name of the stack to watch (overrides the configuration's).
    #[arg(long)]
    pub vehicle: Option<String>,
    /// Stop after this many refreshes (default: until Ctrl-C).
    #[arg(long)]
    pub iterations: Option<u64>,
}

struct Row {
    status: Input<ProcessStatus>,
    telemetry: msg::BytesSub,
    last_status: Option<(Instant, ProcessStatus)>,
    last_snapshot: Option<Telemetry>,
}

fn interval_p99(now: &Telemetry, before: Option<&Telemetry>, name: &str) -> Option<f64> {
    let h = now.get(name)?;
    let mut d: Histogram<u64> = h.clone();
    if let Some(prev) = before.and_then(|b| b.get(name)) {
        let _ = d.subtract(prev);
    }
    (!d.is_empty()).then(|| d.value_at_quantile(0.99) as f64 / 1e3)
}

/// Runs `rtflight top`.
pub fn run(args: &TopArgs) -> Result<ExitCode, String> {
    rtflight_runtime::signals::install();
    iceoryx2::prelude::set_log_level(iceoryx2::prelude::LogLevel::Error);
    let vehicle = crate::sim::vehicle_name(args.vehicle.as_deref(), args.config.as_deref())?;
    let node = msg::create_node(&vehicle, "rtflight-top").map_err(|e| e.to_string())?;
    let mut rows: Vec<(Role, Row)> = Role::ALL
        .iter()
        .map(|r| {
            Ok((
                *r,
                Row {
                    status: rtflight_runtime::ports::subscribe_standalone(
                        &node,
                        &vehicle,
                        &msg::status_suffix(*r),
                    )?,
                    telemetry: msg::telemetry_subscriber(&node, &vehicle, *r)?,
                    last_status: None,
                    last_snapshot: None,
                },
            ))
        })
        .collect::<Result<_, msg::IpcError>>()
        .map_err(|e| e.to_string())?;
    let tty = std::io::stdout().is_terminal();
    let mut n = 0u64;
    while !rtflight_runtime::signals::stop_requested() && args.iterations.is_none_or(|max| n < max)
    {
        std::thread::sleep(Duration::from_secs(1));
        n += 1;
        if tty {
            print!("\x1b[2J\x1b[H");
        }
        println!("rtflight top — vehicle {vehicle:?}");
        println!(
            "{:<10} {:>8} {:>10} {:>12} {:>12} {:>7} {:>9} {:>7} {:>9}",
            "process",
            "pid",
            "rate [Hz]",
            "jitter p99",
            "compute p99",
            "CPU %",
            "missed dl",
            "stale",
            "state"
        );
        for (role, row) in rows.iter_mut() {
            row.status.drain();
            let mut snapshot = None;
            while let Ok(Some(sample)) = row.telemetry.receive() {
                snapshot = decode(&sample).ok();
            }
            let Some(received) = row.status.latest_received() else {
                println!("{:<10} {:>8}", role.name(), "—");
                continue;
            };
            let status = received.value;
            let now = Instant::now();
            let (rate, cpu) = match row.last_status {
                Some((t, prev)) => {
                    let dt = now.duration_since(t).as_secs_f64().max(1e-3);
                    (
                        (status.steps_run.saturating_sub(prev.steps_run)) as f64 / dt,
                        100.0 * (status.cpu_time_ns.saturating_sub(prev.cpu_time_ns)) as f64 * 1e-9
                            / dt,
                    )
                }
                None => (f64::NAN, f64::NAN),
            };
            row.last_status = Some((now, status));
            let (jitter, compute) = match &snapshot {
                Some(s) => (
                    interval_p99(s, row.last_snapshot.as_ref(), "jitter.late"),
                    interval_p99(s, row.last_snapshot.as_ref(), "compute"),
                ),
                None => (None, None),
            };
            if snapshot.is_some() {
                row.last_snapshot = snapshot;
            }
            let us = |v: Option<f64>| v.map_or("—".to_owned(), |x| format!("{x:.1} µs"));
            println!(
                "{:<10} {:>8} {:>10.1} {:>12} {:>12} {:>7.1} {:>9} {:>7} {:>9}",
                role.name(),
                status.header.publisher_pid,
                rate,
                us(jitter),
                us(compute),
                cpu,
                status.missed_deadlines,
                status.stale_inputs,
                format!("{:?}", status.process_state()).to_lowercase()
            );
        }
    }
    Ok(ExitCode::SUCCESS)
}
