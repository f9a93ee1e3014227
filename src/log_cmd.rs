//! Flight logs (ULog): the writer `rtflight sim --log` uses, and `rtflight log`, which reads
//! a log back (`info`: topics, rates, duration, dropouts, messages).

use clap::Subcommand;
use rtflight_config::{Config, ParamNumber};
use rtflight_laws::sim::TopicStore;
use rtflight_ulog::Ulog;
use rtflight_ulog::flight_log::{self, Definitions, Param, StatusEvents};
use rtflight_ulog::topics::{self, Topic};
use rtflight_ulog::writer::Payload;
use std::io::Write as _;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

/// Bytes buffered before a write to the file.
const FLUSH_BYTES: usize = 256 * 1024;

/// The definitions every rtflight log starts with: identity and the PX4-named parameters of
/// `config`.
pub fn definitions(config: &Config, start_us: u64) -> Definitions<'static> {
    Definitions {
        start_us,
        info: vec![
            ("sys_name", "rtflight".to_owned()),
            ("ver_sw", env!("CARGO_PKG_VERSION").to_owned()),
            ("ver_hw", "SITL".to_owned()),
        ],
        params: config
            .px4_params()
            .into_iter()
            .map(|p| {
                let v = match p.value {
                    ParamNumber::Real(x) => Param::F32(x),
                    ParamNumber::Int(i) => Param::I32(i),
                };
                (p.name, v)
            })
            .collect(),
    }
}

/// Writes the in-process reference's topics after each step: the same topics, formats and
/// timestamps as the logger process, so a `sim` log and a lockstep `fly` log compare.
pub struct SimLog {
    path: PathBuf,
    file: std::fs::File,
    buffer: Vec<u8>,
    payload: Payload,
    events: StatusEvents,
}

impl SimLog {
    /// Creates `path` and writes the definitions.
    pub fn create(path: &Path, config: &Config) -> Result<Self, String> {
        let file = std::fs::File::create(path)
            .map_err(|e| format!("cannot create the log {}: {e}", path.display()))?;
        let mut buffer = Vec::with_capacity(FLUSH_BYTES * 2);
        flight_log::write_definitions(&mut buffer, &definitions(config, 0))
            .map_err(|e| e.to_string())?;
        Ok(Self {
            path: path.to_owned(),
            file,
            buffer,
            payload: Payload::with_capacity(256),
            events: StatusEvents::default(),
        })
    }

    /// Logs every topic `store` holds from `step`.
    pub fn step(&mut self, step: u64, store: &TopicStore) -> Result<(), String> {
        for topic in Topic::ALL {
            if topics::encode_from_store(topic, store, step, &mut self.payload) {
                flight_log::write_data(&mut self.buffer, topic, &self.payload)
                    .map_err(|e| e.to_string())?;
            }
        }
        if let Some(s) = store.status.as_ref().filter(|s| s.step == step) {
            self.events
                .observe(&mut self.buffer, s.timestamp_ns / 1000, &s.value)
                .map_err(|e| e.to_string())?;
        }
        if self.buffer.len() >= FLUSH_BYTES {
            self.flush()?;
        }
        Ok(())
    }

    fn flush(&mut self) -> Result<(), String> {
        self.file
            .write_all(&self.buffer)
            .map_err(|e| format!("cannot write the log {}: {e}", self.path.display()))?;
        self.buffer.clear();
        Ok(())
    }

    /// Writes what is buffered and closes the file.
    pub fn finish(mut self) -> Result<PathBuf, String> {
        self.flush()?;
        self.file
            .sync_all()
            .map_err(|e| format!("cannot write the log {}: {e}", self.path.display()))?;
        Ok(self.path)
    }
}

/// `rtflight log` commands.
#[derive(Subcommand, Debug, Clone)]
pub enum LogCommand {
    /// Topics, sample counts and rates, duration, dropouts and logged messages of a log.
    Info {
        /// The ULog file.
        file: PathBuf,
    },
}

/// Reads and parses `path`.
pub fn read(path: &Path) -> Result<Ulog, String> {
    let bytes = std::fs::read(path).map_err(|e| format!("cannot read {}: {e}", path.display()))?;
    Ulog::parse(&bytes).map_err(|e| format!("{}: {e}", path.display()))
}

/// Runs a `rtflight log` command.
pub fn run(command: &LogCommand) -> Result<ExitCode, String> {
    match command {
        LogCommand::Info { file } => {
            let log = read(file)?;
            print!("{}", info_text(&log));
            Ok(ExitCode::SUCCESS)
        }
    }
}

/// The `info` report.
pub fn info_text(log: &Ulog) -> String {
    use std::fmt::Write as _;
    let mut out = String::new();
    let stamps: Vec<u64> = log
        .subscriptions
        .iter()
        .flat_map(|s| {
            let t = s.timestamps();
            [t.first().copied(), t.last().copied()]
        })
        .flatten()
        .collect();
    let first = stamps.iter().min().copied().unwrap_or(0);
    let last = stamps.iter().max().copied().unwrap_or(0);
    let duration = (last - first) as f64 * 1e-6;
    let name = log
        .info("sys_name")
        .map_or_else(|| "?".to_owned(), |v| v.to_string());
    let _ = writeln!(
        out,
        "{name} log: {:.1} s, {} topics, {} parameters, {} logged messages",
        duration,
        log.subscriptions.len(),
        log.params.len(),
        log.logged.len()
    );
    let _ = writeln!(out, "{:<40} {:>9} {:>10}", "topic", "samples", "rate [Hz]");
    for s in &log.subscriptions {
        let rate = if duration > 0.0 {
            s.len() as f64 / duration
        } else {
            0.0
        };
        let _ = writeln!(out, "{:<40} {:>9} {:>10.1}", s.name, s.len(), rate);
    }
    let lost: u64 = log.dropouts.iter().map(|(_, ms)| u64::from(*ms)).sum();
    let _ = writeln!(out, "dropouts: {} ({} ms lost)", log.dropouts.len(), lost);
    if let Some(at) = log.truncated_at {
        let _ = writeln!(
            out,
            "cut short: the file ends inside a message at byte {at} (read up to it)"
        );
    }
    for m in &log.logged {
        let _ = writeln!(
            out,
            "[{:>9.3} s] {} {}",
            m.timestamp_us.saturating_sub(first) as f64 * 1e-6,
            level_name(m.level),
            m.text
        );
    }
    out
}

fn level_name(level: u8) -> &'static str {
    match level {
        b'0' => "EMERGENCY",
        b'1' => "ALERT",
        b'2' => "CRITICAL",
        b'3' => "ERROR",
        b'4' => "WARNING",
        b'5' => "NOTICE",
        b'6' => "INFO",
        b'7' => "DEBUG",
        _ => "?",
    }
}
