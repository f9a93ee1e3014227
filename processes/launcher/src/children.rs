//! The children: spawn one process per role, reap them with `wait4` (exit status and resource
//! usage), stop them with SIGTERM then SIGKILL.

use rtflight_laws::schedule::Role;
use std::os::unix::fs::PermissionsExt;
use std::os::unix::process::CommandExt;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

/// How a child ended.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Exit {
    /// Exit code, if it exited.
    pub code: Option<i32>,
    /// Signal that killed it, if any.
    pub signal: Option<i32>,
    /// User + system CPU time [s].
    pub cpu_time_s: f64,
    /// Peak resident set size [KiB].
    pub max_rss_kib: u64,
}

impl Exit {
    /// "exited with status 2" / "was killed by signal 9 (SIGKILL)".
    pub fn describe(&self) -> String {
        match (self.code, self.signal) {
            (_, Some(s)) => format!("was killed by signal {s} ({})", signal_name(s)),
            (Some(c), None) => format!("exited with status {c}"),
            (None, None) => "ended".to_owned(),
        }
    }

    /// A clean exit.
    pub fn clean(&self) -> bool {
        self.code == Some(0)
    }
}

/// The name of a signal number.
pub fn signal_name(signal: i32) -> &'static str {
    match signal {
        libc::SIGHUP => "SIGHUP",
        libc::SIGINT => "SIGINT",
        libc::SIGQUIT => "SIGQUIT",
        libc::SIGILL => "SIGILL",
        libc::SIGABRT => "SIGABRT",
        libc::SIGBUS => "SIGBUS",
        libc::SIGFPE => "SIGFPE",
        libc::SIGKILL => "SIGKILL",
        libc::SIGSEGV => "SIGSEGV",
        libc::SIGPIPE => "SIGPIPE",
        libc::SIGTERM => "SIGTERM",
        _ => "signal",
    }
}

/// One running (or ended) process of the stack.
#[derive(Debug)]
pub struct ChildProcess {
    /// Its role.
    pub role: Role,
    /// Its pid.
    pub pid: i32,
    /// How it ended, once reaped.
    pub exit: Option<Exit>,
    child: std::process::Child,
}

/// Where the role binaries are: `$RTFLIGHT_BIN_DIR`, else beside the running executable.
pub fn binary_dir() -> PathBuf {
    if let Some(dir) = std::env::var_os("RTFLIGHT_BIN_DIR") {
        return PathBuf::from(dir);
    }
    std::env::current_exe()
        .ok()
        .and_then(|p| p.parent().map(Path::to_path_buf))
        .unwrap_or_else(|| PathBuf::from("."))
}

/// The path of `role`'s binary, checked to exist and be executable.
pub fn binary(dir: &Path, role: Role) -> Result<PathBuf, String> {
    let path = dir.join(format!("rtflight-{}", role.name()));
    let meta = std::fs::metadata(&path).map_err(|_| {
        format!(
            "cannot start the {role} process: {} does not exist (build every binary with `cargo build --release --workspace`, or set RTFLIGHT_BIN_DIR)",
            path.display()
        )
    })?;
    if !meta.is_file() || meta.permissions().mode() & 0o111 == 0 {
        return Err(format!(
            "cannot start the {role} process: {} is not an executable file",
            path.display()
        ));
    }
    Ok(path)
}

impl ChildProcess {
    /// Starts `path` with `args` in its own process group (so a terminal's Ctrl-C reaches only
    /// the launcher, which stops the children in order).
    pub fn spawn(role: Role, path: &Path, args: &[String]) -> Result<Self, String> {
        let child = Command::new(path)
            .args(args)
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .stderr(Stdio::inherit())
            .process_group(0)
            .spawn()
            .map_err(|e| format!("cannot start {}: {e}", path.display()))?;
        Ok(Self {
            role,
            pid: child.id() as i32,
            exit: None,
            child,
        })
    }

    /// Reaps the child if it has ended; returns its exit the first time.
    pub fn poll(&mut self) -> Option<Exit> {
        if self.exit.is_some() {
            return None;
        }
        let exit = wait4(self.pid, libc::WNOHANG)?;
        self.exit = Some(exit);
        Some(exit)
    }

    /// Sends `signal` if still running.
    pub fn signal(&self, signal: i32) {
        if self.exit.is_none() {
            // SAFETY: kill(2) on our own, not yet reaped child.
            unsafe { libc::kill(self.pid, signal) };
        }
    }

    /// SIGTERM, wait up to `grace`, then SIGKILL; always reaps.
    pub fn stop(&mut self, grace: Duration) -> Exit {
        if let Some(e) = self.exit {
            return e;
        }
        self.signal(libc::SIGTERM);
        let deadline = Instant::now() + grace;
        while Instant::now() < deadline {
            if let Some(e) = self.poll() {
                return e;
            }
            std::thread::sleep(Duration::from_millis(5));
        }
        self.signal(libc::SIGKILL);
        let exit = wait4(self.pid, 0).unwrap_or(Exit {
            code: None,
            signal: Some(libc::SIGKILL),
            cpu_time_s: 0.0,
            max_rss_kib: 0,
        });
        self.exit = Some(exit);
        let _ = self.child.try_wait();
        exit
    }
}

fn wait4(pid: i32, flags: i32) -> Option<Exit> {
    let mut status = 0;
    // SAFETY: `usage` is written by the kernel.
    let mut usage: libc::rusage = unsafe { core::mem::zeroed() };
    // SAFETY: valid pointers; `pid` is our child.
    let rc = unsafe { libc::wait4(pid, &mut status, flags, &mut usage) };
    if rc != pid {
        return None;
    }
    let tv = |t: libc::timeval| t.tv_sec as f64 + t.tv_usec as f64 * 1e-6;
    let (code, signal) = if libc::WIFEXITED(status) {
        (Some(libc::WEXITSTATUS(status)), None)
    } else if libc::WIFSIGNALED(status) {
        (None, Some(libc::WTERMSIG(status)))
    } else {
        (None, None)
    };
    Some(Exit {
        code,
        signal,
        cpu_time_s: tv(usage.ru_utime) + tv(usage.ru_stime),
        max_rss_kib: usage.ru_maxrss.max(0) as u64,
    })
}
