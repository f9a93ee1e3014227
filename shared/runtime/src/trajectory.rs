//! Ground-truth trajectory CSV, one row per physics step. Floats are printed with Rust's
//! shortest round-trip formatting, so reading a file back gives the same bits, and two runs
//! that computed the same trajectory produce byte-identical files. Rows are formatted and
//! written on a separate thread so the plant's step path does no I/O.

use crate::error::TrajectoryError;
use rtflight_laws::stages::GroundTruth;
use std::fmt::Write as _;
use std::io::Write as _;
use std::path::Path;
use std::sync::mpsc::{Receiver, SyncSender, TrySendError, sync_channel};
use std::thread::JoinHandle;

/// The header row.
pub const HEADER: &str = "time_s,x_m,y_m,z_m,vx_mps,vy_mps,vz_mps,qw,qx,qy,qz,p_radps,q_radps,r_radps,motor0,motor1,motor2,motor3,motor4,motor5,motor6,motor7";

/// Appends the CSV row of step `step` (period `step_ns`) to `out`.
pub fn write_row(out: &mut String, step: u64, step_ns: u64, t: &GroundTruth) {
    // Division is correctly rounded: whole seconds print as whole numbers.
    let time = (step * step_ns) as f64 / 1e9;
    let _ = write!(
        out,
        "{time},{},{},{},{},{},{},{},{},{},{},{},{},{}",
        t.position.x,
        t.position.y,
        t.position.z,
        t.velocity.x,
        t.velocity.y,
        t.velocity.z,
        t.attitude.w,
        t.attitude.i,
        t.attitude.j,
        t.attitude.k,
        t.angular_velocity.x,
        t.angular_velocity.y,
        t.angular_velocity.z
    );
    for m in &t.motor_command[..8] {
        let _ = write!(out, ",{m}");
    }
    out.push('\n');
}

/// Writes rows on a background thread.
pub struct TrajectoryWriter {
    sender: Option<SyncSender<(u64, GroundTruth)>>,
    thread: Option<JoinHandle<Result<(), TrajectoryError>>>,
    blocking: bool,
    dropped: u64,
}

impl TrajectoryWriter {
    /// Creates `path` and the writer thread for rows of physics period `step_ns` [ns].
    /// `blocking`: a full queue blocks the caller (lockstep, where every row matters) instead
    /// of dropping the row (real time).
    pub fn create_with_period(
        path: &Path,
        blocking: bool,
        step_ns: u64,
    ) -> Result<Self, TrajectoryError> {
        let file = std::fs::File::create(path).map_err(|error| TrajectoryError::Create {
            path: path.to_owned(),
            error,
        })?;
        let (sender, receiver) = sync_channel(8192);
        let owned = path.to_owned();
        let thread = std::thread::Builder::new()
            .name("trajectory".into())
            .spawn(move || write_all(file, receiver, step_ns, &owned))
            .map_err(|e| TrajectoryError::Writer(format!("cannot start: {e}")))?;
        Ok(Self {
            sender: Some(sender),
            thread: Some(thread),
            blocking,
            dropped: 0,
        })
    }

    /// Queues the row of `step`.
    pub fn push(&mut self, step: u64, truth: &GroundTruth) {
        self.push_waiting(step, truth, || {});
    }

    /// Queues the row of `step`; when the queue is full in blocking mode, calls
    /// `while_waiting` (the plant's heartbeat: waiting for the disk is not a hang) between
    /// short sleeps until there is room.
    pub fn push_waiting(
        &mut self,
        step: u64,
        truth: &GroundTruth,
        mut while_waiting: impl FnMut(),
    ) {
        let Some(sender) = &self.sender else { return };
        let mut row = (step, *truth);
        loop {
            match sender.try_send(row) {
                Ok(()) => return,
                Err(TrySendError::Full(r)) if self.blocking => {
                    row = r;
                    while_waiting();
                    std::thread::sleep(std::time::Duration::from_micros(200));
                }
                Err(TrySendError::Full(_)) => {
                    self.dropped += 1;
                    return;
                }
                Err(TrySendError::Disconnected(_)) => return,
            }
        }
    }

    /// Rows dropped because the writer fell behind (real-time mode).
    pub fn dropped(&self) -> u64 {
        self.dropped
    }

    /// Flushes and closes the file.
    pub fn finish(mut self) -> Result<(), TrajectoryError> {
        self.sender.take();
        match self.thread.take() {
            Some(t) => t
                .join()
                .map_err(|_| TrajectoryError::Writer("panicked".to_owned()))?,
            None => Ok(()),
        }
    }
}

fn write_all(
    file: std::fs::File,
    rows: Receiver<(u64, GroundTruth)>,
    step_ns: u64,
    path: &Path,
) -> Result<(), TrajectoryError> {
    let mut w = std::io::BufWriter::with_capacity(1 << 16, file);
    let err = |error: std::io::Error| TrajectoryError::Write {
        path: path.to_owned(),
        error,
    };
    writeln!(w, "{HEADER}").map_err(err)?;
    let mut line = String::with_capacity(512);
    for (step, truth) in rows {
        line.clear();
        write_row(&mut line, step, step_ns, &truth);
        w.write_all(line.as_bytes()).map_err(err)?;
    }
    w.flush().map_err(err)
}
