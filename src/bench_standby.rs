//! `rtflight bench standby`: what an active standby (`[runtime.<role>] standby = "active"`)
//! costs. The same real-time flight twice in one run — without standbys, then with one for each
//! chosen role — on the same machine, pacing and rates: the CPU each role takes (both of its
//! instances), and the end-to-end latency (IMU sample → actuator output) p50/p99 of each.

use clap::Args;
use rtflight_launcher::FlyOptions;
use rtflight_launcher::soak::{SoakOptions, SoakReport, soak};
use rtflight_laws::schedule::Role;
use rtflight_msg::Named;
use rtflight_runtime::StackArgs;
use std::path::PathBuf;
use std::process::ExitCode;

/// Options of `rtflight bench standby`.
#[derive(Args, Debug, Clone)]
pub struct BenchStandbyArgs {
    /// Configuration file (default: embedded); its `standby` keys are set by the benchmark.
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Mission file, flown again after each landing (default: the embedded survey mission).
    #[arg(long)]
    pub mission: Option<PathBuf>,
    /// How long each of the two flights lasts [s].
    #[arg(long, default_value_t = 60.0)]
    pub duration: f64,
    /// Roles given a standby in the second flight, comma-separated (default: every control
    /// role).
    #[arg(long, value_delimiter = ',', value_parser = Role::parse_name)]
    pub roles: Option<Vec<Role>>,
    /// Print one JSON object.
    #[arg(long)]
    pub json: bool,
}

/// One flight's figures.
struct Figures {
    /// Per role: CPU of its instances together [% of one core].
    cpu_percent: Vec<(Role, f64)>,
    e2e_p50_us: Option<f64>,
    e2e_p99_us: Option<f64>,
    overruns: u64,
}

/// The configuration `base` (a file's text) with `standby` set for `roles` (and `"off"` for
/// the others).
fn with_standby(base: &str, roles: &[Role]) -> Result<String, String> {
    let mut table: toml::Table = base
        .parse()
        .map_err(|e| format!("the configuration: {e}"))?;
    let runtime = table
        .entry("runtime")
        .or_insert_with(|| toml::Value::Table(toml::Table::new()));
    let Some(runtime) = runtime.as_table_mut() else {
        return Err("the configuration's [runtime] is not a table".to_owned());
    };
    for role in Role::ALL.into_iter().filter(|r| r.restartable()) {
        let section = runtime
            .entry(role.name())
            .or_insert_with(|| toml::Value::Table(toml::Table::new()));
        let Some(section) = section.as_table_mut() else {
            return Err(format!(
                "the configuration's [runtime.{role}] is not a table"
            ));
        };
        let value = if roles.contains(&role) {
            "active"
        } else {
            "off"
        };
        section.insert("standby".to_owned(), toml::Value::String(value.to_owned()));
    }
    Ok(table.to_string())
}

fn figures(report: &SoakReport) -> Figures {
    let cpu_percent = Role::ALL
        .into_iter()
        .filter(|r| r.restartable())
        .map(|role| {
            let standby = format!("{} standby", role.name());
            let percent: f64 = report
                .processes
                .iter()
                .filter(|(name, _)| name == role.name() || *name == standby)
                .filter_map(|(_, series)| {
                    let (first, last) = (series.first()?, series.last()?);
                    let dt = last.t_s - first.t_s;
                    (dt > 0.0 && first.pid == last.pid)
                        .then(|| (last.cpu_s - first.cpu_s) / dt * 100.0)
                })
                .sum();
            (role, percent)
        })
        .collect();
    let e2e = &report.flight.latency["end_to_end"]["e2e.imu_to_actuator"];
    Figures {
        cpu_percent,
        e2e_p50_us: e2e["p50_us"].as_f64(),
        e2e_p99_us: e2e["p99_us"].as_f64(),
        overruns: report.flight.latency["processes"]
            .as_object()
            .map_or(0, |m| {
                m.values().filter_map(|p| p["overruns"].as_u64()).sum()
            }),
    }
}

/// Runs `rtflight bench standby`.
pub fn run(args: &BenchStandbyArgs) -> Result<ExitCode, String> {
    let base = match &args.config {
        Some(path) => std::fs::read_to_string(path)
            .map_err(|e| format!("cannot read {}: {e}", path.display()))?,
        None => rtflight_config::DEFAULT_CONFIG.to_owned(),
    };
    let roles = args
        .roles
        .clone()
        .unwrap_or_else(|| Role::ALL.into_iter().filter(|r| r.restartable()).collect());
    if let Some(role) = roles.iter().find(|r| !r.restartable()) {
        return Err(format!(
            "the {role} is the simulated world: it has no standby"
        ));
    }
    let dir = std::env::temp_dir().join(format!("rtflight-bench-standby-{}", std::process::id()));
    std::fs::create_dir_all(&dir).map_err(|e| format!("{}: {e}", dir.display()))?;
    let mut runs = Vec::new();
    for (label, with) in [("without", &[][..]), ("with", &roles[..])] {
        let path = dir.join(format!("{label}.toml"));
        std::fs::write(&path, with_standby(&base, with)?)
            .map_err(|e| format!("{}: {e}", path.display()))?;
        eprintln!(
            "rtflight bench standby: {label} standbys, {} s",
            args.duration
        );
        let options = SoakOptions {
            fly: FlyOptions {
                stack: StackArgs {
                    config: Some(path),
                    mission: args.mission.clone(),
                    ..StackArgs::default()
                },
                ..FlyOptions::default()
            },
            duration_s: args.duration,
            kills_per_minute: 0.0,
            sample_every_s: 2.0,
            report: None,
        };
        let report = soak(&options).map_err(|e| format!("{label} standbys: {e}"))?;
        if !report.flight.summary.completed && !report.flight.duration_reached {
            return Err(format!(
                "{label} standbys: the flight did not run its duration"
            ));
        }
        runs.push((label, figures(&report)));
    }
    let _ = std::fs::remove_dir_all(&dir);
    let (off, on) = (&runs[0].1, &runs[1].1);
    let ratio = |a: Option<f64>, b: Option<f64>| match (a, b) {
        (Some(a), Some(b)) if a > 0.0 => Some(b / a),
        _ => None,
    };
    if args.json {
        let cpu: serde_json::Map<String, serde_json::Value> = off
            .cpu_percent
            .iter()
            .zip(&on.cpu_percent)
            .map(|((role, a), (_, b))| {
                (
                    role.name().to_owned(),
                    serde_json::json!({
                        "without_percent": a, "with_percent": b,
                        "ratio": ratio(Some(*a), Some(*b)),
                        "standby": roles.contains(role),
                    }),
                )
            })
            .collect();
        println!(
            "{}",
            serde_json::json!({
                "duration_s": args.duration,
                "cpu": cpu,
                "e2e_p50_us": {"without": off.e2e_p50_us, "with": on.e2e_p50_us,
                    "ratio": ratio(off.e2e_p50_us, on.e2e_p50_us)},
                "e2e_p99_us": {"without": off.e2e_p99_us, "with": on.e2e_p99_us,
                    "ratio": ratio(off.e2e_p99_us, on.e2e_p99_us)},
                "overruns": {"without": off.overruns, "with": on.overruns},
            })
        );
    } else {
        println!(
            "active standby: the same {} s real-time flight without and with",
            args.duration
        );
        println!(
            "{:<10} {:>14} {:>14} {:>7}",
            "role", "CPU without %", "CPU with %", "ratio"
        );
        for ((role, a), (_, b)) in off.cpu_percent.iter().zip(&on.cpu_percent) {
            let r = ratio(Some(*a), Some(*b)).map_or("-".to_owned(), |r| format!("{r:.2}"));
            println!("{:<10} {a:>14.2} {b:>14.2} {r:>7}", role.name());
        }
        let us = |v: Option<f64>| v.map_or("-".to_owned(), |v| format!("{v:.1}"));
        println!(
            "e2e p50 [µs] {} → {}; p99 {} → {}; overruns {} → {}",
            us(off.e2e_p50_us),
            us(on.e2e_p50_us),
            us(off.e2e_p99_us),
            us(on.e2e_p99_us),
            off.overruns,
            on.overruns
        );
    }
    Ok(ExitCode::SUCCESS)
}
