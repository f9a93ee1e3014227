//! The flight logger beside the stack (`rtflight-logger`): started once per flight, never
//! restarted (a new instance could not continue the dead one's file), waited for before the
//! go so that it sees the flight from its first step, stopped first at the end so that it
//! reads the last samples while their publishers are still up. Its death costs the rest of
//! the log and nothing else: the supervisor stops reporting it alive, and the lockstep plant
//! stops waiting for it.

use crate::children::{self, Exit};
use crate::error::SpawnError;
use crate::supervisor::Supervisor;
use iceoryx2::prelude::*;
use rtflight_msg as msg;
use rtflight_msg::{ProcessState, Wire};
use rtflight_runtime::{Input, InputPort, StackArgs};
use std::path::{Path, PathBuf};
use std::time::Duration;

/// The logger writes out its buffer (up to `[logger] buffer_kib`) before it exits.
const STOP_GRACE: Duration = Duration::from_secs(20);

/// What became of a flight's log.
#[derive(Debug, Clone)]
pub struct LogReport {
    /// The file.
    pub path: PathBuf,
    /// The logger's last figures.
    pub status: Option<msg::LoggerStatus>,
    /// How the logger ended.
    pub exit: Option<Exit>,
    /// It died before the flight ended: the log stops there.
    pub died_in_flight: bool,
}

impl LogReport {
    /// The JSON object of `fly --json`.
    pub fn to_json(&self) -> serde_json::Value {
        let s = self.status.unwrap_or_default();
        serde_json::json!({
            "path": self.path.display().to_string(),
            "file_bytes": s.file_bytes,
            "messages": s.messages,
            "dropped_bytes": s.dropped_bytes,
            "dropouts": s.dropouts,
            "samples_lost": s.samples_lost,
            "buffer_high_water_bytes": s.buffer_high_water,
            "write_failed": s.write_failed,
            "storage_full": s.storage_full,
            "complete": self.complete(),
            "died_in_flight": self.died_in_flight,
            "cpu_time_s": self.exit.map(|e| e.cpu_time_s),
            "max_rss_kib": self.exit.map(|e| e.max_rss_kib),
            "exit": self.exit.map(|e| e.describe()),
        })
    }

    /// The logger closed the file after the flight with nothing dropped or lost.
    pub fn complete(&self) -> bool {
        !self.died_in_flight
            && self.status.is_some_and(|s| {
                s.state == ProcessState::Finished as u8
                    && s.dropped_bytes == 0
                    && s.samples_lost == 0
                    && !s.write_failed
                    && !s.storage_full
            })
    }

    /// One line for the summary.
    pub fn line(&self) -> String {
        let s = self.status.unwrap_or_default();
        let mut line = format!(
            "log: {} ({:.1} MB, {} messages",
            self.path.display(),
            s.file_bytes as f64 * 1e-6,
            s.messages
        );
        if s.dropped_bytes > 0 || s.samples_lost > 0 {
            line += &format!(
                "; dropped {} bytes in {} dropouts, {} samples lost before reading",
                s.dropped_bytes, s.dropouts, s.samples_lost
            );
        }
        if s.storage_full {
            line += "; stopped at the disk's free-space floor, [logger] min_free_mb";
        }
        if let Some(e) = self.exit {
            line += &format!("; logger CPU {:.2} s", e.cpu_time_s);
        }
        line += ")";
        if self.died_in_flight {
            line += &format!(
                "; the logger {} during the flight: the log ends there",
                self.exit
                    .map_or_else(|| "ended".to_owned(), |e| e.describe())
            );
        }
        line
    }
}

/// The running logger.
pub struct FlightLogger {
    path: PathBuf,
    child: children::Auxiliary,
    status: Input<msg::LoggerStatus>,
    died_in_flight: bool,
}

impl FlightLogger {
    /// Starts `binary` writing `path` for the stack `stack` describes.
    pub fn spawn(
        binary: &Path,
        stack: &StackArgs,
        path: &Path,
        node: &Node<rtflight_msg::Ipc>,
        vehicle: &str,
    ) -> Result<Self, SpawnError> {
        let status = rtflight_runtime::ports::subscribe_standalone::<msg::LoggerStatus>(
            node,
            vehicle,
            msg::LoggerStatus::NAME,
        )
        .map_err(SpawnError::Subscribe)?;
        let mut args = StackArgs {
            truth_csv: None,
            deprecated_trajectory: None,
            ..stack.clone()
        }
        .to_args();
        args.extend(["--log".to_owned(), path.display().to_string()]);
        Ok(Self {
            path: path.to_path_buf(),
            child: children::Auxiliary::spawn_once(binary, &args)?,
            status,
            died_in_flight: false,
        })
    }

    /// The live instance's pid.
    pub fn pid(&self) -> Option<i32> {
        self.child.pid()
    }

    /// Its subscriptions are up (it has said so).
    pub fn ready(&self) -> bool {
        self.status.drain();
        self.status
            .latest_received()
            .is_some_and(|s| s.value.state >= ProcessState::Ready as u8)
    }

    /// It has ended (before being stopped: it died, or could not start).
    pub fn ended(&self) -> Option<Exit> {
        self.child.last_exit
    }

    /// Reaps a dead logger and tells the supervisor (which tells the plant); returns a line
    /// for the log when it died.
    pub fn poll(
        &mut self,
        supervisor: &mut Supervisor,
        node: &Node<rtflight_msg::Ipc>,
    ) -> Option<String> {
        let line = self.child.poll(|| {
            node.try_cleanup_dead_nodes();
        });
        if line.is_some() {
            self.died_in_flight = true;
        }
        supervisor.set_logger(self.child.pid());
        line.map(|l| {
            format!(
                "{l}; the flight goes on, its log ends there: {}",
                self.path.display()
            )
        })
    }

    /// Stops it (it writes out what it holds) and reports.
    pub fn stop(mut self, supervisor: &mut Supervisor) -> LogReport {
        supervisor.set_logger(None);
        self.child.stop(STOP_GRACE);
        self.status.drain();
        LogReport {
            path: self.path,
            status: self.status.latest_received().map(|s| s.value),
            exit: self.child.last_exit,
            died_in_flight: self.died_in_flight,
        }
    }
}

/// `<dir>/<UTC date>_<time>_<mission>.ulg`: where `fly` puts a log it names itself.
pub fn default_path(dir: &Path, mission: &str) -> PathBuf {
    let secs = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_secs());
    let (y, mo, d) = civil_from_days((secs / 86_400) as i64);
    let t = secs % 86_400;
    let name: String = mission
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '-' {
                c
            } else {
                '_'
            }
        })
        .collect();
    dir.join(format!(
        "{y:04}-{mo:02}-{d:02}_{:02}-{:02}-{:02}_{name}.ulg",
        t / 3600,
        t / 60 % 60,
        t % 60
    ))
}

/// Whether `name` is one `fly` gives the logs it names itself ([`default_path`]):
/// `YYYY-MM-DD_HH-MM-SS_<mission>.ulg`. Retention touches nothing else.
pub fn is_flight_log_name(name: &str) -> bool {
    let b = name.as_bytes();
    let digits = |r: std::ops::Range<usize>| b[r].iter().all(u8::is_ascii_digit);
    name.ends_with(".ulg")
        && b.len() > 24
        && digits(0..4)
        && b[4] == b'-'
        && digits(5..7)
        && b[7] == b'-'
        && digits(8..10)
        && b[10] == b'_'
        && digits(11..13)
        && b[13] == b'-'
        && digits(14..16)
        && b[16] == b'-'
        && digits(17..19)
        && b[19] == b'_'
}

/// Which logs retention deletes before a new one is opened: `logs` are (name, bytes), the
/// oldest first is the smallest name (the names begin with their UTC time); deleted oldest
/// first until at most `max_logs − 1` remain (room for the new one) and they hold at most
/// `max_total_bytes`. A limit of 0 is none.
pub fn retention_plan(
    logs: &[(String, u64)],
    max_logs: usize,
    max_total_bytes: u64,
) -> Vec<String> {
    let mut sorted: Vec<&(String, u64)> = logs.iter().collect();
    sorted.sort_by(|a, b| a.0.cmp(&b.0));
    let mut count = sorted.len();
    let mut total: u64 = sorted.iter().map(|(_, bytes)| bytes).sum();
    let mut deleted = Vec::new();
    for (name, bytes) in sorted {
        let too_many = max_logs > 0 && count >= max_logs;
        let too_big = max_total_bytes > 0 && total > max_total_bytes;
        if !(too_many || too_big) {
            break;
        }
        deleted.push(name.clone());
        count -= 1;
        total -= bytes;
    }
    deleted
}

/// Applies `[logger] max_logs` and `max_total_mb` to `dir` before a flight opens a log
/// there: deletes the oldest of the logs `fly` named itself, returns their paths. A missing
/// directory has nothing to delete.
pub fn enforce_retention(
    dir: &Path,
    max_logs: u32,
    max_total_mb: u32,
) -> std::io::Result<Vec<PathBuf>> {
    if max_logs == 0 && max_total_mb == 0 {
        return Ok(Vec::new());
    }
    let entries = match std::fs::read_dir(dir) {
        Ok(entries) => entries,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(Vec::new()),
        Err(e) => return Err(e),
    };
    let mut logs = Vec::new();
    for entry in entries {
        let entry = entry?;
        let meta = entry.metadata()?;
        if let Some(name) = entry.file_name().to_str()
            && meta.is_file()
            && is_flight_log_name(name)
        {
            logs.push((name.to_owned(), meta.len()));
        }
    }
    let mut deleted = Vec::new();
    for name in retention_plan(&logs, max_logs as usize, u64::from(max_total_mb) << 20) {
        let path = dir.join(name);
        std::fs::remove_file(&path)?;
        deleted.push(path);
    }
    Ok(deleted)
}

/// The proleptic Gregorian date of a day count since 1970-01-01 (H. Hinnant's algorithm).
fn civil_from_days(z: i64) -> (i64, u32, u32) {
    let z = z + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z.rem_euclid(146_097);
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = (doy - (153 * mp + 2) / 5 + 1) as u32;
    let m = if mp < 10 { mp + 3 } else { mp - 9 } as u32;
    (yoe + era * 400 + i64::from(m <= 2), m, d)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn civil_dates() {
        assert_eq!(civil_from_days(0), (1970, 1, 1));
        assert_eq!(civil_from_days(11_016), (2000, 2, 29));
        assert_eq!(civil_from_days(20_803), (2026, 12, 16));
    }

    #[test]
    fn a_default_path_is_dated_and_names_the_mission_safely() {
        let p = default_path(Path::new("logs"), "survey 2/b");
        let name = p.file_name().unwrap().to_string_lossy().into_owned();
        assert!(p.starts_with("logs"));
        assert!(name.ends_with("_survey_2_b.ulg"), "{name}");
        assert_eq!(name.len(), "2026-12-16_15-51-29_survey_2_b.ulg".len());
        assert!(is_flight_log_name(&name), "{name}");
    }

    #[test]
    fn a_log_stopped_at_the_floor_is_incomplete_and_its_line_says_why() {
        let status = msg::LoggerStatus {
            state: ProcessState::Finished as u8,
            storage_full: true,
            ..msg::LoggerStatus::default()
        };
        let report = LogReport {
            path: PathBuf::from("logs/x.ulg"),
            status: Some(status),
            exit: None,
            died_in_flight: false,
        };
        assert!(!report.complete());
        assert!(
            report
                .line()
                .contains("free-space floor, [logger] min_free_mb")
        );
        assert_eq!(report.to_json()["storage_full"], true);
        let full = LogReport {
            status: Some(msg::LoggerStatus {
                storage_full: false,
                ..status
            }),
            ..report
        };
        assert!(full.complete() && !full.line().contains("floor"));
    }

    #[test]
    fn only_the_names_fly_gives_are_flight_logs() {
        assert!(is_flight_log_name("2026-12-16_15-51-29_paper.ulg"));
        for other in [
            "paper.ulg",
            "2026-12-16_15-51-29_paper.csv",
            "2026-12-16_15-51-29.ulg",
            "2026-12-16T15-51-29_paper.ulg",
            "x026-12-16_15-51-29_paper.ulg",
            "mine_2026-12-16_15-51-29_paper.ulg",
        ] {
            assert!(!is_flight_log_name(other), "{other}");
        }
    }

    fn logs(list: &[(&str, u64)]) -> Vec<(String, u64)> {
        list.iter().map(|(n, b)| ((*n).to_owned(), *b)).collect()
    }

    #[test]
    fn retention_deletes_the_oldest_until_the_new_log_fits_both_limits() {
        let three = logs(&[
            ("2026-12-03_00-00-00_c.ulg", 30),
            ("2026-12-01_00-00-00_a.ulg", 10),
            ("2026-12-02_00-00-00_b.ulg", 20),
        ]);
        // No limit, or limits already met: nothing.
        assert!(retention_plan(&three, 0, 0).is_empty());
        assert!(retention_plan(&three, 4, 60).is_empty());
        // At most 3 logs with the new one: the oldest of three goes (by name, not by order).
        assert_eq!(retention_plan(&three, 3, 0), ["2026-12-01_00-00-00_a.ulg"]);
        assert_eq!(retention_plan(&three, 1, 0).len(), 3);
        // At most 45 bytes: a (10) then b (20) go, leaving 30.
        assert_eq!(
            retention_plan(&three, 0, 45),
            ["2026-12-01_00-00-00_a.ulg", "2026-12-02_00-00-00_b.ulg"]
        );
        // Both: the stricter decides.
        assert_eq!(retention_plan(&three, 3, 55).len(), 1);
        assert_eq!(retention_plan(&three, 3, 29).len(), 3);
    }

    #[test]
    fn retention_in_a_directory_deletes_only_old_flight_logs() {
        let dir = std::env::temp_dir().join(format!("rtflight-retention-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        let mib = vec![0u8; 1 << 20];
        for name in [
            "2026-12-01_10-00-00_paper.ulg",
            "2026-12-02_10-00-00_paper.ulg",
            "2026-12-03_10-00-00_paper.ulg",
            "mine.ulg",
            "2026-12-01_09-00-00_notes.txt",
        ] {
            std::fs::write(dir.join(name), &mib).unwrap();
        }
        std::fs::create_dir(dir.join("2025-01-01_00-00-00_dir.ulg")).unwrap();
        // 2 MiB at most: the oldest flight log goes; what fly did not name stays.
        let deleted = enforce_retention(&dir, 0, 2).unwrap();
        assert_eq!(deleted, [dir.join("2026-12-01_10-00-00_paper.ulg")]);
        let mut left: Vec<String> = std::fs::read_dir(&dir)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        left.sort();
        assert_eq!(
            left,
            [
                "2025-01-01_00-00-00_dir.ulg",
                "2026-12-01_09-00-00_notes.txt",
                "2026-12-02_10-00-00_paper.ulg",
                "2026-12-03_10-00-00_paper.ulg",
                "mine.ulg"
            ]
        );
        // At most 2 logs with the new one: one more goes.
        assert_eq!(enforce_retention(&dir, 2, 0).unwrap().len(), 1);
        // No limits, and a directory that does not exist: nothing, no error.
        assert!(enforce_retention(&dir, 0, 0).unwrap().is_empty());
        assert!(
            enforce_retention(&dir.join("none"), 5, 5)
                .unwrap()
                .is_empty()
        );
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
