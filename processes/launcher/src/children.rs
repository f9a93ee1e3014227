//! The children: spawn one process per role (in its own process group, with a parent-death
//! signal so no child outlives the launcher unnoticed, and for a restart the restore envelope
//! on its standard input), watch each through a pidfd (readable the moment it ends), reap
//! them with `wait4` (exit status and resource usage), stop them with SIGTERM then SIGKILL.

use crate::error::{ActivateError, SpawnError};
use rtflight_laws::schedule::Role;
use std::os::fd::{AsRawFd, FromRawFd, OwnedFd};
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
    /// Context switches, voluntary and involuntary (the work a wake-up costs the kernel;
    /// unlike CPU time, a count a noisy machine does not blur).
    pub context_switches: u64,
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
    /// CLOCK_MONOTONIC when it was spawned [ns].
    pub spawned_ns: u64,
    child: std::process::Child,
    pidfd: Option<OwnedFd>,
    /// A spare's standard input: the restore envelope written here activates it.
    stdin: Option<std::process::ChildStdin>,
}

/// How a child is started.
#[derive(Debug, Clone, Default)]
pub struct SpawnOptions {
    /// The launcher's pid, passed on so the child can tell it is supervised.
    pub supervisor_pid: u32,
    /// The signal the kernel sends the child when the launcher dies (0: none).
    pub parent_death_signal: i32,
    /// A restart: the restore envelope to write to its standard input.
    pub restore: Option<Vec<u8>>,
    /// A spare: it starts, then waits for its envelope on its standard input.
    pub spare: bool,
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
pub fn binary(dir: &Path, role: Role) -> Result<PathBuf, SpawnError> {
    binary_named(dir, &format!("rtflight-{}", role.name()), role)
}

/// The path of binary `name`, which runs `role`, checked to exist and be executable.
pub fn binary_named(dir: &Path, name: &str, role: Role) -> Result<PathBuf, SpawnError> {
    let path = dir.join(name);
    let Ok(meta) = std::fs::metadata(&path) else {
        return Err(SpawnError::Missing { role, path });
    };
    if !meta.is_file() || meta.permissions().mode() & 0o111 == 0 {
        return Err(SpawnError::NotExecutable { role, path });
    }
    Ok(path)
}

impl ChildProcess {
    /// Starts `path` with `args` in its own process group (so a terminal's Ctrl-C reaches only
    /// the launcher, which stops the children in order).
    pub fn spawn(
        role: Role,
        path: &Path,
        args: &[String],
        options: &SpawnOptions,
    ) -> Result<Self, SpawnError> {
        let mut command = Command::new(path);
        for v in crate::systemd::ENV {
            command.env_remove(v);
        }
        command
            .args(args)
            .stdin(if options.restore.is_some() || options.spare {
                Stdio::piped()
            } else {
                Stdio::null()
            })
            .stdout(Stdio::null())
            .stderr(Stdio::inherit())
            .process_group(0)
            .env(
                rtflight_runtime::signals::SUPERVISOR_PID_ENV,
                options.supervisor_pid.to_string(),
            );
        command.env_remove(rtflight_runtime::restore::RESTORE_ENV);
        command.env_remove(rtflight_runtime::restore::SPARE_ENV);
        if options.restore.is_some() {
            command.env(rtflight_runtime::restore::RESTORE_ENV, "1");
        }
        if options.spare {
            command.env(rtflight_runtime::restore::SPARE_ENV, "1");
        }
        if options.parent_death_signal != 0 {
            command.env(
                rtflight_runtime::signals::PARENT_DEATH_SIGNAL_ENV,
                options.parent_death_signal.to_string(),
            );
        }
        let spawned_ns = rtflight_runtime::clock::monotonic_ns();
        let mut child = command.spawn().map_err(|source| SpawnError::Start {
            path: path.to_path_buf(),
            source,
        })?;
        if let Some(bytes) = &options.restore
            && let Some(mut stdin) = child.stdin.take()
        {
            use std::io::Write;
            // The envelope is far below the pipe's capacity: this never blocks on the child.
            if let Err(e) = stdin.write_all(bytes) {
                eprintln!("rtflight: cannot hand rtflight-{role} its restore envelope: {e}");
            }
        }
        let stdin = if options.spare {
            child.stdin.take()
        } else {
            None
        };
        let pid = child.id() as i32;
        Ok(Self {
            role,
            pid,
            exit: None,
            spawned_ns,
            child,
            pidfd: pidfd_open(pid),
            stdin,
        })
    }

    /// Activates a spare: writes the restore envelope and closes its standard input.
    pub fn activate(&mut self, envelope: &[u8]) -> Result<(), ActivateError> {
        use std::io::Write;
        let mut stdin = self.stdin.take().ok_or(ActivateError::NotSpare)?;
        stdin
            .write_all(envelope)
            .map_err(|source| ActivateError::Write {
                pid: self.pid,
                source,
            })
    }

    /// Lets a spare go: closes its standard input, which ends it.
    pub fn release(&mut self) {
        self.stdin.take();
    }

    /// The pidfd (readable once the child has ended), if the kernel has them.
    pub fn pidfd(&self) -> Option<i32> {
        if self.exit.is_some() {
            return None;
        }
        self.pidfd.as_ref().map(AsRawFd::as_raw_fd)
    }

    /// Reaps the child if it has ended; returns its exit the first time.
    pub fn poll(&mut self) -> Option<Exit> {
        if self.exit.is_some() {
            return None;
        }
        let exit = wait4(self.pid, libc::WNOHANG)?;
        self.ended(exit);
        Some(exit)
    }

    /// Records the reaped child's `exit` and closes what the launcher held of it (its pidfd):
    /// the record of an ended instance is kept for the report, its descriptor is not (a
    /// one-hour soak with a kill a minute leaked one per kill).
    fn ended(&mut self, exit: Exit) {
        self.exit = Some(exit);
        self.pidfd = None;
        self.stdin = None;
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
            context_switches: 0,
        });
        self.ended(exit);
        let _ = self.child.try_wait();
        exit
    }
}

/// The simulator a `--simulator mavlink` flight runs in: the built-in plant serving PX4's
/// simulator API. It is the world, not a part of the stack: not supervised, never restarted,
/// stopped after the stack, and gone with the launcher (SIGTERM on the launcher's death).
pub struct World {
    main: ChildProcess,
    /// Programs the world runs beside itself (gpsd on its GPS receiver), stopped first.
    helpers: Vec<ChildProcess>,
}

fn world_options() -> SpawnOptions {
    SpawnOptions {
        supervisor_pid: std::process::id(),
        parent_death_signal: libc::SIGTERM,
        ..SpawnOptions::default()
    }
}

impl World {
    /// Starts `path` with `args`.
    pub fn spawn(path: &Path, args: &[String]) -> Result<Self, SpawnError> {
        ChildProcess::spawn(Role::Plant, path, args, &world_options()).map(|main| Self {
            main,
            helpers: Vec::new(),
        })
    }

    /// Starts `path` with `args` beside the world (it dies with the launcher as the world
    /// does); on failure the world is stopped.
    pub fn add_helper(&mut self, path: &Path, args: &[String]) -> Result<(), SpawnError> {
        match ChildProcess::spawn(Role::Plant, path, args, &world_options()) {
            Ok(c) => {
                self.helpers.push(c);
                Ok(())
            }
            Err(e) => {
                self.stop(Duration::from_secs(1));
                Err(e)
            }
        }
    }

    /// How it ended, if it has.
    pub fn poll(&mut self) -> Option<Exit> {
        self.main.poll()
    }

    /// Stops it (SIGTERM, then SIGKILL after `grace`) and reaps it, its helpers first.
    pub fn stop(&mut self, grace: Duration) -> Exit {
        for h in &mut self.helpers {
            h.stop(grace);
        }
        self.main.stop(grace)
    }
}

/// Waits until something accepts TCP connections at `address`, up to `limit`.
pub fn wait_for_tcp(address: &str, limit: Duration) {
    let start = std::time::Instant::now();
    while start.elapsed() < limit {
        let up = std::net::ToSocketAddrs::to_socket_addrs(address)
            .ok()
            .and_then(|mut a| a.next())
            .is_some_and(|a| {
                std::net::TcpStream::connect_timeout(&a, Duration::from_millis(100)).is_ok()
            });
        if up {
            return;
        }
        std::thread::sleep(Duration::from_millis(50));
    }
}

/// A process beside the control loop (the ground-station endpoint `rtflight-gcs`): its
/// death never stops the flight; it is reaped and started again after a backoff that
/// doubles from 200 ms to 5 s, and its iceoryx2 node is swept before the restart (its
/// publishers would otherwise use up the topics' publisher slots).
pub struct Auxiliary {
    path: PathBuf,
    args: Vec<String>,
    restart: bool,
    child: Option<ChildProcess>,
    /// How the last instance ended.
    pub last_exit: Option<Exit>,
    restart_at: Option<std::time::Instant>,
    backoff: Duration,
    /// Times it was started again.
    pub restarts: u32,
    /// Pids of every instance, in order.
    pub pids: Vec<i32>,
}

impl Auxiliary {
    /// Starts `path` with `args`; it is started again whenever it dies.
    pub fn spawn(path: &Path, args: &[String]) -> Result<Self, SpawnError> {
        Self::start_new(path, args, true)
    }

    /// Starts `path` with `args` once: a death is reaped and not followed by a restart (the
    /// flight logger: a new instance could not continue the file the dead one was writing).
    pub fn spawn_once(path: &Path, args: &[String]) -> Result<Self, SpawnError> {
        Self::start_new(path, args, false)
    }

    fn start_new(path: &Path, args: &[String], restart: bool) -> Result<Self, SpawnError> {
        let mut a = Self {
            path: path.to_path_buf(),
            args: args.to_vec(),
            restart,
            last_exit: None,
            child: None,
            restart_at: None,
            backoff: Duration::from_millis(200),
            restarts: 0,
            pids: Vec::new(),
        };
        a.start()?;
        Ok(a)
    }

    fn start(&mut self) -> Result<(), SpawnError> {
        let child = ChildProcess::spawn(
            Role::Commander,
            &self.path,
            &self.args,
            &SpawnOptions {
                supervisor_pid: std::process::id(),
                parent_death_signal: libc::SIGTERM,
                ..SpawnOptions::default()
            },
        )?;
        self.pids.push(child.pid);
        self.child = Some(child);
        Ok(())
    }

    /// The live instance's pid.
    pub fn pid(&self) -> Option<i32> {
        self.child
            .as_ref()
            .filter(|c| c.exit.is_none())
            .map(|c| c.pid)
    }

    /// Reaps a dead instance and starts the next when its backoff is over; `sweep` removes
    /// the dead node's resources. Returns a line for the log when something happened.
    pub fn poll(&mut self, sweep: impl FnOnce()) -> Option<String> {
        if let Some(child) = self.child.as_mut()
            && let Some(exit) = child.poll()
        {
            let name = self
                .path
                .file_name()
                .map_or_else(String::new, |n| n.to_string_lossy().into_owned());
            let pid = child.pid;
            self.child = None;
            self.last_exit = Some(exit);
            sweep();
            if !self.restart {
                return Some(format!("{name} (pid {pid}) {}", exit.describe()));
            }
            let line = format!(
                "{name} (pid {pid}) {}; restarting in {} ms",
                exit.describe(),
                self.backoff.as_millis()
            );
            self.restart_at = Some(std::time::Instant::now() + self.backoff);
            self.backoff = (self.backoff * 2).min(Duration::from_secs(5));
            return Some(line);
        }
        if self
            .restart_at
            .is_some_and(|t| std::time::Instant::now() >= t)
        {
            self.restart_at = None;
            self.restarts += 1;
            if let Err(e) = self.start() {
                self.restart_at = Some(std::time::Instant::now() + self.backoff);
                return Some(e.to_string());
            }
        }
        None
    }

    /// Stops it (SIGTERM, then SIGKILL after `grace`) and reaps it.
    pub fn stop(&mut self, grace: Duration) -> Option<Exit> {
        self.restart_at = None;
        let exit = self.child.as_mut().map(|c| c.stop(grace));
        if exit.is_some() {
            self.last_exit = exit;
        }
        exit
    }
}

fn pidfd_open(pid: i32) -> Option<OwnedFd> {
    // SAFETY: plain syscall; the result is a new file descriptor we own, or −1.
    let fd = unsafe { libc::syscall(libc::SYS_pidfd_open, pid, 0) };
    // SAFETY: `fd` was just returned by the kernel and is owned by nobody else.
    (fd >= 0).then(|| unsafe { OwnedFd::from_raw_fd(fd as i32) })
}

/// Waits until one of `fds` is readable (a child ended) or `timeout` passes; returns the
/// indices of the readable ones.
pub fn wait_any(fds: &[i32], timeout: Duration, ready: &mut Vec<usize>) {
    ready.clear();
    let mut pollfds: Vec<libc::pollfd> = fds
        .iter()
        .map(|fd| libc::pollfd {
            fd: *fd,
            events: libc::POLLIN,
            revents: 0,
        })
        .collect();
    let ts = libc::timespec {
        tv_sec: timeout.as_secs() as libc::time_t,
        tv_nsec: timeout.subsec_nanos() as libc::c_long,
    };
    // SAFETY: `pollfds` is a valid array of `len` pollfds; the timespec is valid; no sigmask.
    let rc = unsafe {
        libc::ppoll(
            pollfds.as_mut_ptr(),
            pollfds.len() as libc::nfds_t,
            &ts,
            core::ptr::null(),
        )
    };
    if rc > 0 {
        for (i, p) in pollfds.iter().enumerate() {
            if p.revents != 0 {
                ready.push(i);
            }
        }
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
        context_switches: (usage.ru_nvcsw.max(0) + usage.ru_nivcsw.max(0)) as u64,
    })
}

#[cfg(test)]
mod tests {
    #![allow(
        clippy::unwrap_used,
        reason = "a test fails by panicking: an unwrap, expect or panic is its assertion, with the reason in the message"
    )]
    use super::*;

    #[test]
    fn a_missing_or_non_executable_binary_is_refused_with_what_to_do() {
        let dir = std::env::temp_dir().join(format!("rtflight-bins-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let e = binary(&dir, Role::Mixer).unwrap_err();
        assert!(
            matches!(
                e,
                SpawnError::Missing {
                    role: Role::Mixer,
                    ..
                }
            ),
            "{e:?}"
        );
        assert!(e.to_string().contains("RTFLIGHT_BIN_DIR"), "{e}");
        let path = dir.join("rtflight-mixer");
        std::fs::write(&path, "#!/bin/sh\n").unwrap();
        let e = binary(&dir, Role::Mixer).unwrap_err();
        assert!(matches!(e, SpawnError::NotExecutable { .. }), "{e:?}");
        std::fs::set_permissions(&path, std::fs::Permissions::from_mode(0o755)).unwrap();
        assert_eq!(binary(&dir, Role::Mixer).unwrap(), path);
        std::fs::remove_dir_all(&dir).unwrap();
    }

    fn open_descriptors() -> usize {
        std::fs::read_dir("/proc/self/fd").unwrap().count()
    }

    /// An ended instance's record stays (the report names it); its descriptors go, however
    /// it ended: the launcher of a long run restarts hundreds of processes.
    #[test]
    fn a_reaped_child_leaves_no_descriptor_behind() {
        let options = SpawnOptions {
            spare: true,
            ..SpawnOptions::default()
        };
        let before = open_descriptors();
        let mut ended = Vec::new();
        for _ in 0..5 {
            let mut quick =
                ChildProcess::spawn(Role::Mixer, Path::new("/bin/true"), &[], &options).unwrap();
            while quick.poll().is_none() {
                std::thread::sleep(Duration::from_millis(2));
            }
            let mut slow = ChildProcess::spawn(
                Role::Mixer,
                Path::new("/bin/sleep"),
                &["5".into()],
                &options,
            )
            .unwrap();
            assert!(slow.stop(Duration::from_millis(50)).signal.is_some());
            ended.extend([quick, slow]);
        }
        assert!(
            ended
                .iter()
                .all(|c| c.exit.is_some() && c.pidfd().is_none())
        );
        // Ten ended instances, each with a pidfd and pipes: a leak is ten or more. Other
        // tests of this binary open files concurrently: a couple are theirs.
        let after = open_descriptors();
        assert!(
            after <= before + 2,
            "{before} descriptors before, {after} after"
        );
    }
}
