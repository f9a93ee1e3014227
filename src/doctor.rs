//! `rtflight doctor`: is this machine ready to run the stack in real time, and if not, what
//! to change. One line per check — pass, warn or fail — with what was measured and the exact
//! fix. The anchors for the list: rt-tests (cyclictest's timer loop for the probe), `rtcheck`
//! and ROS 2 `realtime_tools`; the traps of a companion board (RT throttling, a powersave
//! governor, logind's `RemoveIPC`) from `docs/reference-estimation-faults-deploy.md`.
//!
//! Every check that reads the machine reads it under a [`Host`] root (`/` here, a directory
//! tree in the tests), so each verdict is tested on the files a kernel would show.

use rtflight_config::{Config, Endpoint};
use rtflight_laws::schedule::Role;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

#[derive(clap::Args, Debug)]
pub struct DoctorArgs {
    /// The configuration to check the machine against (default: the embedded one).
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Print `{"checks": [{"name", "status", "measured", "fix"}, …]}`.
    #[arg(long)]
    pub json: bool,
    /// Length of the latency probe (a timer loop at the rate loop's priority, on its core) [s].
    #[arg(long, default_value_t = 3.0)]
    pub probe_seconds: f64,
}

/// A check's verdict.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum Status {
    Pass,
    Warn,
    Fail,
}

impl Status {
    fn name(self) -> &'static str {
        match self {
            Status::Pass => "pass",
            Status::Warn => "warn",
            Status::Fail => "fail",
        }
    }
}

/// One line of the report.
#[derive(Debug, Clone, PartialEq)]
pub struct Check {
    pub name: &'static str,
    pub status: Status,
    /// What was found, with numbers.
    pub measured: String,
    /// The change that fixes it (empty when it passes).
    pub fix: String,
}

fn check(name: &'static str, status: Status, measured: String, fix: &str) -> Check {
    Check {
        name,
        status,
        measured,
        fix: if status == Status::Pass {
            String::new()
        } else {
            fix.to_owned()
        },
    }
}

/// Where `/proc`, `/sys`, `/etc` and `/boot` are read from.
pub struct Host {
    pub root: PathBuf,
}

impl Host {
    /// This machine: the files under `/`.
    pub fn this_machine() -> Self {
        Self {
            root: PathBuf::from("/"),
        }
    }

    fn read(&self, path: &str) -> Option<String> {
        std::fs::read_to_string(self.root.join(path.trim_start_matches('/'))).ok()
    }

    fn trimmed(&self, path: &str) -> Option<String> {
        self.read(path).map(|s| s.trim().to_owned())
    }
}

/// A kernel CPU list (`0-3,6`) as core numbers; `None` if malformed.
pub fn parse_cpu_list(text: &str) -> Option<Vec<usize>> {
    let mut cores = Vec::new();
    for part in text.trim().split(',').filter(|p| !p.is_empty()) {
        match part.split_once('-') {
            Some((a, b)) => {
                let (a, b): (usize, usize) = (a.parse().ok()?, b.parse().ok()?);
                cores.extend(a..=b);
            }
            None => cores.push(part.parse().ok()?),
        }
    }
    Some(cores)
}

/// PREEMPT_RT: bounded latencies under load (`/sys/kernel/realtime`, or `uname -v`).
pub fn preempt_rt(host: &Host) -> Check {
    let flag = host.trimmed("/sys/kernel/realtime");
    let version = host.trimmed("/proc/sys/kernel/version").unwrap_or_default();
    let rt = flag.as_deref() == Some("1") || version.contains("PREEMPT_RT");
    check(
        "kernel.preempt_rt",
        if rt { Status::Pass } else { Status::Warn },
        format!(
            "{} ({version})",
            if rt { "PREEMPT_RT" } else { "not PREEMPT_RT" }
        ),
        "install a PREEMPT_RT kernel (Debian: apt-get install linux-image-rt-$(dpkg --print-architecture); Raspberry Pi OS and Jetson: the vendor's RT kernel) and reboot into it",
    )
}

/// RT throttling: once SCHED_FIFO threads have used `runtime` of a `period`, the kernel parks
/// them all for the rest of it.
pub fn rt_throttling(host: &Host) -> Check {
    let runtime = host
        .trimmed("/proc/sys/kernel/sched_rt_runtime_us")
        .and_then(|s| s.parse::<i64>().ok());
    let period = host
        .trimmed("/proc/sys/kernel/sched_rt_period_us")
        .and_then(|s| s.parse::<i64>().ok())
        .unwrap_or(1_000_000);
    let fix = "sysctl -w kernel.sched_rt_runtime_us=-1, and to keep it: echo 'kernel.sched_rt_runtime_us = -1' > /etc/sysctl.d/90-rtflight.conf (no process of the stack busy-spins by default, so nothing can starve the machine)";
    match runtime {
        Some(-1) => check(
            "kernel.rt_throttling",
            Status::Pass,
            "off (sched_rt_runtime_us = -1)".into(),
            fix,
        ),
        Some(r) if r >= period => check(
            "kernel.rt_throttling",
            Status::Pass,
            format!("off (sched_rt_runtime_us = {r}, its period {period})"),
            fix,
        ),
        Some(r) => check(
            "kernel.rt_throttling",
            Status::Warn,
            format!(
                "on: SCHED_FIFO threads parked for {} ms of every {} ms once they used {} ms (sched_rt_runtime_us = {r})",
                (period - r) / 1000,
                period / 1000,
                r / 1000
            ),
            fix,
        ),
        None => check(
            "kernel.rt_throttling",
            Status::Warn,
            "unknown (no /proc/sys/kernel/sched_rt_runtime_us)".into(),
            fix,
        ),
    }
}

/// The kernel's timer: high-resolution timers (without them a sleep rounds to a tick) and
/// the tick rate, from the kernel's build configuration.
pub fn timers(host: &Host) -> Check {
    let release = host
        .trimmed("/proc/sys/kernel/osrelease")
        .unwrap_or_default();
    let path = format!("/boot/config-{release}");
    let Some(config) = host.read(&path) else {
        return check(
            "kernel.timers",
            Status::Warn,
            format!("the kernel's configuration is not at {path}"),
            "install the kernel's config file (Debian ships it in /boot) to let doctor check CONFIG_HIGH_RES_TIMERS and CONFIG_HZ",
        );
    };
    let value = |key: &str| {
        config.lines().find_map(|l| {
            l.strip_prefix(key)
                .and_then(|rest| rest.strip_prefix('='))
                .map(str::to_owned)
        })
    };
    let hrt = value("CONFIG_HIGH_RES_TIMERS").as_deref() == Some("y");
    let hz = value("CONFIG_HZ").unwrap_or_else(|| "?".into());
    let nohz_full = value("CONFIG_NO_HZ_FULL").as_deref() == Some("y");
    check(
        "kernel.timers",
        if hrt { Status::Pass } else { Status::Fail },
        format!(
            "high-resolution timers {}, CONFIG_HZ={hz}, CONFIG_NO_HZ_FULL {}",
            if hrt { "on" } else { "off" },
            if nohz_full { "y" } else { "n" }
        ),
        "use a kernel built with CONFIG_HIGH_RES_TIMERS=y: without it every sleep of the loops rounds up to a tick",
    )
}

/// The clock source: every loop reads the clock several times a step.
pub fn clocksource(host: &Host) -> Check {
    let current = host
        .trimmed("/sys/devices/system/clocksource/clocksource0/current_clocksource")
        .unwrap_or_default();
    let available = host
        .trimmed("/sys/devices/system/clocksource/clocksource0/available_clocksource")
        .unwrap_or_default();
    // The CPU's own counters are read in user space (vDSO); the others take a syscall or an
    // I/O read each time.
    let fast = ["tsc", "arch_sys_counter", "kvm-clock", "riscv_clocksource"];
    let status = if fast.contains(&current.as_str()) {
        Status::Pass
    } else {
        Status::Warn
    };
    check(
        "kernel.clocksource",
        status,
        format!("{current:?} (available: {available})"),
        "switch to the CPU's counter: echo tsc > /sys/devices/system/clocksource/clocksource0/current_clocksource (arm64: arch_sys_counter), or clocksource=tsc on the kernel command line",
    )
}

/// The cores the configuration names, and the ones the rate loop runs on.
fn configured_cores(config: &Config) -> Vec<(Role, usize)> {
    Role::ALL
        .into_iter()
        .filter_map(|r| config.placement(r).core.map(|c| (r, c)))
        .collect()
}

/// The 800 Hz chain's cores: the estimator, rate loop, mixer and actuator (and the plant,
/// the chain's source in simulation).
fn chain_cores(config: &Config) -> Vec<usize> {
    let mut cores: Vec<usize> = configured_cores(config)
        .into_iter()
        .filter(|(r, _)| {
            matches!(
                r,
                Role::Plant | Role::Estimator | Role::Attitude | Role::Mixer | Role::Actuator
            )
        })
        .map(|(_, c)| c)
        .collect();
    cores.sort_unstable();
    cores.dedup();
    cores
}

/// Every configured core exists and is online.
pub fn cores(host: &Host, config: &Config) -> Check {
    let online = host
        .trimmed("/sys/devices/system/cpu/online")
        .and_then(|s| parse_cpu_list(&s))
        .unwrap_or_default();
    let missing: Vec<String> = configured_cores(config)
        .into_iter()
        .filter(|(_, c)| !online.contains(c))
        .map(|(r, c)| format!("[runtime.{}] core = {c}", r.name()))
        .collect();
    let online_text = host
        .trimmed("/sys/devices/system/cpu/online")
        .unwrap_or_else(|| "?".into());
    check(
        "cores.configured",
        if missing.is_empty() {
            Status::Pass
        } else {
            Status::Fail
        },
        if missing.is_empty() {
            format!("every configured core is online (online: {online_text})")
        } else {
            format!(
                "{} not online here (online: {online_text})",
                missing.join(", ")
            )
        },
        &format!(
            "set each [runtime.<role>] core to an online core ({online_text}), or to -1 to leave the placement to the kernel; config/companion.toml places the stack on a 4-core board"
        ),
    )
}

/// `isolcpus`, `nohz_full` and `rcu_nocbs` for the chain's cores: the kernel's own work and
/// other processes kept off them.
pub fn isolation(host: &Host, config: &Config) -> Check {
    let cmdline = host.trimmed("/proc/cmdline").unwrap_or_default();
    let chain = chain_cores(config);
    let listed = |key: &str| -> Vec<usize> {
        cmdline
            .split_whitespace()
            .find_map(|w| w.strip_prefix(key).and_then(|v| v.strip_prefix('=')))
            .map(|v| {
                // isolcpus takes flags before the list: isolcpus=nohz,domain,2-3
                let list = v
                    .rsplit(',')
                    .take_while(|p| !p.chars().any(char::is_alphabetic));
                let list: Vec<&str> = list.collect();
                let list: Vec<&str> = list.into_iter().rev().collect();
                parse_cpu_list(&list.join(",")).unwrap_or_default()
            })
            .unwrap_or_default()
    };
    let missing: Vec<&str> = ["isolcpus", "nohz_full", "rcu_nocbs"]
        .into_iter()
        .filter(|k| !chain.iter().all(|c| listed(k).contains(c)))
        .collect();
    let cores: Vec<String> = chain.iter().map(usize::to_string).collect();
    let cores = cores.join(",");
    check(
        "cores.isolation",
        if missing.is_empty() && !chain.is_empty() {
            Status::Pass
        } else {
            Status::Warn
        },
        if chain.is_empty() {
            "the chain is not pinned (no [runtime.<role>] core)".into()
        } else if missing.is_empty() {
            format!("the chain's cores {cores} are isolated")
        } else {
            format!(
                "the chain's cores {cores} lack {} on the kernel command line",
                missing.join(", ")
            )
        },
        &format!(
            "add isolcpus={cores} nohz_full={cores} rcu_nocbs={cores} to the kernel command line (Debian: GRUB_CMDLINE_LINUX in /etc/default/grub, then update-grub; Raspberry Pi: /boot/firmware/cmdline.txt) and keep one core for the rest of the system"
        ),
    )
}

/// The cpufreq governor of the chain's cores: an idle-happy governor stretches the first
/// steps after every pause.
pub fn governor(host: &Host, config: &Config) -> Check {
    let mut found = Vec::new();
    let mut slow = Vec::new();
    for core in chain_cores(config) {
        if let Some(g) = host.trimmed(&format!(
            "/sys/devices/system/cpu/cpu{core}/cpufreq/scaling_governor"
        )) {
            if g != "performance" {
                slow.push(core);
            }
            found.push(format!("cpu{core} {g}"));
        }
    }
    let fix = "cpupower frequency-set -g performance (or echo performance > /sys/devices/system/cpu/cpuN/cpufreq/scaling_governor for each chain core)";
    if found.is_empty() {
        return check(
            "cores.governor",
            Status::Pass,
            "no cpufreq on the chain's cores (a fixed frequency)".into(),
            fix,
        );
    }
    check(
        "cores.governor",
        if slow.is_empty() {
            Status::Pass
        } else {
            Status::Warn
        },
        found.join(", "),
        fix,
    )
}

/// irqbalance spreads interrupts onto every core, isolated ones included.
pub fn irqbalance(host: &Host) -> Check {
    let running = std::fs::read_dir(host.root.join("proc"))
        .map(|dir| {
            dir.flatten().any(|e| {
                e.file_name()
                    .to_string_lossy()
                    .bytes()
                    .all(|b| b.is_ascii_digit())
                    && std::fs::read_to_string(e.path().join("comm"))
                        .is_ok_and(|c| c.trim() == "irqbalance")
            })
        })
        .unwrap_or(false);
    check(
        "cores.irqbalance",
        if running { Status::Warn } else { Status::Pass },
        if running {
            "irqbalance is running".into()
        } else {
            "irqbalance is not running".into()
        },
        "keep interrupts off the chain's cores: IRQBALANCE_BANNED_CPULIST=<chain cores> in /etc/default/irqbalance, or systemctl disable --now irqbalance",
    )
}

/// Swap: the control processes lock their memory; the launcher, logger and ground-station
/// endpoint do not.
pub fn swap(host: &Host, config: &Config) -> Check {
    let devices = host
        .read("/proc/swaps")
        .map(|s| s.lines().skip(1).filter(|l| !l.trim().is_empty()).count())
        .unwrap_or(0);
    let status = if devices > 0 && !config.runtime.mlockall {
        Status::Warn
    } else {
        Status::Pass
    };
    check(
        "memory.swap",
        status,
        format!(
            "{devices} swap device(s); [runtime] mlockall = {}",
            config.runtime.mlockall
        ),
        "set [runtime] mlockall = true (the default) so that no control process is ever paged out, or swapoff -a",
    )
}

/// The first uid of a regular user (`/etc/login.defs` SYS_UID_MAX + 1; 1000 by default).
fn first_regular_uid(host: &Host) -> u32 {
    host.read("/etc/login.defs")
        .and_then(|text| {
            text.lines().find_map(|l| {
                let mut f = l.split_whitespace();
                (f.next() == Some("SYS_UID_MAX")).then(|| f.next()?.parse::<u32>().ok())?
            })
        })
        .map_or(1000, |max| max + 1)
}

/// logind's `RemoveIPC` (default yes): deletes every POSIX shared-memory segment of a
/// regular user when that user's last session ends — an SSH logout takes the running
/// stack's iceoryx2 segments with it. System users and root are exempt.
pub fn remove_ipc(host: &Host, uid: u32, user: &str) -> Check {
    let mut files = vec![host.read("/etc/systemd/logind.conf").unwrap_or_default()];
    if let Ok(dir) = std::fs::read_dir(host.root.join("etc/systemd/logind.conf.d")) {
        let mut paths: Vec<PathBuf> = dir.flatten().map(|e| e.path()).collect();
        paths.sort();
        files.extend(paths.iter().filter_map(|p| std::fs::read_to_string(p).ok()));
    }
    // The last setting wins, drop-ins after the main file, in name order.
    let mut remove = true;
    for text in &files {
        for line in text.lines().map(str::trim) {
            if let Some(v) = line.strip_prefix("RemoveIPC=") {
                remove = !matches!(v.trim(), "no" | "false" | "0" | "off");
            }
        }
    }
    let regular = uid >= first_regular_uid(host);
    let measured = format!(
        "RemoveIPC={}; the stack runs as {user} (uid {uid}, {})",
        if remove { "yes" } else { "no" },
        if uid == 0 {
            "root: exempt"
        } else if regular {
            "a regular user: its segments go when its last session ends"
        } else {
            "a system user: exempt"
        }
    );
    check(
        "memory.remove_ipc",
        if remove && regular && uid != 0 {
            Status::Fail
        } else {
            Status::Pass
        },
        measured,
        "run the stack as a system user (rtflight service print --user NAME with a user from useradd --system), or set RemoveIPC=no in /etc/systemd/logind.conf.d/rtflight.conf and restart systemd-logind",
    )
}

/// `/dev/shm`: room for the vehicle's segments. One vehicle's segments, spares and standbys
/// included, measured in a real-time flight of the default configuration: 24 MB of files;
/// twice that is asked.
pub fn dev_shm(host: &Host) -> Check {
    const NEED_MB: u64 = 48;
    let path = host.root.join("dev/shm");
    let Some((size, free)) = statvfs_mb(&path) else {
        return check(
            "memory.dev_shm",
            Status::Fail,
            format!("{} cannot be read", path.display()),
            "mount a tmpfs on /dev/shm (it holds every iceoryx2 segment)",
        );
    };
    check(
        "memory.dev_shm",
        if free >= NEED_MB {
            Status::Pass
        } else {
            Status::Fail
        },
        format!("{size} MB, {free} MB free; a vehicle needs up to {NEED_MB} MB"),
        "enlarge it: mount -o remount,size=256M /dev/shm (and the same in /etc/fstab)",
    )
}

fn statvfs_mb(path: &Path) -> Option<(u64, u64)> {
    let (size, free) = rtflight_runtime::disk::space_bytes(path).ok()?;
    Some((size >> 20, free >> 20))
}

/// Effective capabilities of this process (`CapEff` of `/proc/self/status`).
fn effective_caps(host: &Host) -> u64 {
    host.read("/proc/self/status")
        .and_then(|s| {
            s.lines()
                .find_map(|l| l.strip_prefix("CapEff:"))
                .and_then(|v| u64::from_str_radix(v.trim(), 16).ok())
        })
        .unwrap_or(0)
}

const CAP_IPC_LOCK: u32 = 14;
const CAP_SYS_NICE: u32 = 23;

fn rlimit(resource: libc::__rlimit_resource_t) -> Option<u64> {
    let mut r = libc::rlimit {
        rlim_cur: 0,
        rlim_max: 0,
    };
    // SAFETY: getrlimit writes into the struct we own.
    (unsafe { libc::getrlimit(resource, &mut r) } == 0).then_some(r.rlim_cur)
}

fn limit_text(v: Option<u64>) -> String {
    match v {
        Some(libc::RLIM_INFINITY) => "unlimited".into(),
        Some(v) => v.to_string(),
        None => "?".into(),
    }
}

/// SCHED_FIFO at the highest configured priority, tried for real in a thread.
pub fn sched_fifo(host: &Host, config: &Config) -> Check {
    let highest = Role::ALL
        .into_iter()
        .map(|r| config.placement(r).priority)
        .max()
        .unwrap_or(0);
    let rtprio = rlimit(libc::RLIMIT_RTPRIO);
    let nice_cap = effective_caps(host) & (1 << CAP_SYS_NICE) != 0;
    let tried = std::thread::spawn(move || {
        let param = libc::sched_param {
            sched_priority: i32::from(highest),
        };
        // SAFETY: sets this (short-lived) thread's own policy.
        unsafe { libc::pthread_setschedparam(libc::pthread_self(), libc::SCHED_FIFO, &param) }
    })
    .join()
    .unwrap_or(libc::EPERM);
    let measured = format!(
        "SCHED_FIFO {highest}: {} (RLIMIT_RTPRIO {}, CAP_SYS_NICE {})",
        if tried == 0 {
            "granted".to_owned()
        } else {
            format!("refused ({})", std::io::Error::from_raw_os_error(tried))
        },
        limit_text(rtprio),
        if nice_cap { "yes" } else { "no" }
    );
    check(
        "permissions.sched_fifo",
        if highest == 0 || tried == 0 {
            Status::Pass
        } else {
            Status::Fail
        },
        measured,
        &format!(
            "allow real-time priorities up to {highest}: LimitRTPRIO={highest} in the service (rtflight service print), or '<user> - rtprio {highest}' in /etc/security/limits.d/rtflight.conf and log in again"
        ),
    )
}

/// RLIMIT_MEMLOCK against what `mlockall` of the stack needs: up to 16 MB an instance (a
/// control process is 9.6–11 MB locked; spares and standbys are instances too).
pub fn memlock(host: &Host, config: &Config) -> Check {
    let instances = Role::ALL.len() as u64 * if config.any_active_standby() { 2 } else { 1 } + 6;
    let need = instances * 16 * 1024 * 1024;
    let limit = rlimit(libc::RLIMIT_MEMLOCK);
    let cap = effective_caps(host) & (1 << CAP_IPC_LOCK) != 0;
    // Each process has its own limit: one instance's 16 MB is what must fit.
    let per_process = 16 * 1024 * 1024;
    let ok = !config.runtime.mlockall
        || cap
        || limit.is_some_and(|l| l == libc::RLIM_INFINITY || l >= per_process);
    check(
        "permissions.memlock",
        if ok { Status::Pass } else { Status::Fail },
        format!(
            "RLIMIT_MEMLOCK {} bytes, CAP_IPC_LOCK {}; each process locks up to 16 MB ({} MB for {instances} instances)",
            limit_text(limit),
            if cap { "yes" } else { "no" },
            need / (1024 * 1024)
        ),
        "LimitMEMLOCK=infinity in the service, or '<user> - memlock unlimited' in /etc/security/limits.d/rtflight.conf",
    )
}

/// Each serial port the configuration uses: it exists, is a character device and opens.
pub fn serial_ports(config: &Config) -> Check {
    let mut used: Vec<(&str, &Endpoint)> = Vec::new();
    if config.output_link().ok().flatten().is_some() {
        used.push(("[actuator.mavlink] url", &config.actuator_mavlink.url));
    }
    if config.sensor_source() == Ok(rtflight_config::SensorSource::Board) {
        used.push(("[sensors.board] url", &config.sensors_board.url));
    }
    let gcs = &config.gcs;
    for (key, link) in [
        ("[gcs] link_0", &gcs.link_0),
        ("[gcs] link_1", &gcs.link_1),
        ("[gcs] link_2", &gcs.link_2),
        ("[gcs] link_3", &gcs.link_3),
    ] {
        if let Some(l) = link {
            used.push((key, l));
        }
    }
    let mut found = Vec::new();
    let mut bad = Vec::new();
    for (key, endpoint) in used {
        let Endpoint::Serial { path, baud } = endpoint else {
            continue;
        };
        match open_serial(path) {
            Ok(()) => found.push(format!("{key} {path} at {baud} baud: opens")),
            Err(why) => bad.push(format!("{key} {path}: {why}")),
        }
    }
    if found.is_empty() && bad.is_empty() {
        return check(
            "devices.serial",
            Status::Pass,
            "no serial port configured".into(),
            "",
        );
    }
    let status = if bad.is_empty() {
        Status::Pass
    } else {
        Status::Fail
    };
    found.extend(bad);
    check(
        "devices.serial",
        status,
        found.join("; "),
        "connect the device or correct the path; a port that exists but does not open needs the stack's user in the dialout group (usermod -aG dialout <user>)",
    )
}

fn open_serial(path: &str) -> Result<(), String> {
    use std::os::unix::fs::{FileTypeExt, OpenOptionsExt};
    let meta = std::fs::metadata(path).map_err(|e| format!("{e}"))?;
    if !meta.file_type().is_char_device() {
        return Err("not a character device".into());
    }
    std::fs::OpenOptions::new()
        .read(true)
        .write(true)
        .custom_flags(libc::O_NOCTTY | libc::O_NONBLOCK)
        .open(path)
        .map(|_| ())
        .map_err(|e| format!("{e}"))
}

/// The probe's figures [ns].
#[derive(Debug, Clone, Copy)]
pub struct Probe {
    pub samples: usize,
    pub p50_ns: u64,
    pub p99_ns: u64,
    pub max_ns: u64,
}

/// cyclictest's method: a thread on `core` at SCHED_FIFO `priority` sleeps to absolute
/// deadlines one `period_ns` apart and records how late it woke.
pub fn run_probe(core: Option<usize>, priority: u8, period_ns: u64, seconds: f64) -> Probe {
    let handle = std::thread::spawn(move || {
        if let Some(c) = core {
            core_affinity::set_for_current(core_affinity::CoreId { id: c });
        }
        if priority > 0 {
            let param = libc::sched_param {
                sched_priority: i32::from(priority),
            };
            // SAFETY: sets this thread's own policy.
            unsafe { libc::pthread_setschedparam(libc::pthread_self(), libc::SCHED_FIFO, &param) };
        }
        let count = ((seconds * 1e9) / period_ns as f64).max(1.0) as usize;
        let mut late = Vec::with_capacity(count);
        let mut next = rtflight_runtime::clock::monotonic_ns() + period_ns;
        for _ in 0..count {
            let ts = libc::timespec {
                tv_sec: (next / 1_000_000_000) as libc::time_t,
                tv_nsec: (next % 1_000_000_000) as libc::c_long,
            };
            // SAFETY: an absolute sleep on CLOCK_MONOTONIC with a valid timespec.
            unsafe {
                libc::clock_nanosleep(
                    libc::CLOCK_MONOTONIC,
                    libc::TIMER_ABSTIME,
                    &ts,
                    std::ptr::null_mut(),
                )
            };
            late.push(rtflight_runtime::clock::monotonic_ns().saturating_sub(next));
            next += period_ns;
        }
        late
    });
    let mut late = handle.join().unwrap_or_default();
    late.sort_unstable();
    let at = |q: f64| {
        late.get(((late.len() as f64 - 1.0) * q).round() as usize)
            .copied()
            .unwrap_or(0)
    };
    Probe {
        samples: late.len(),
        p50_ns: at(0.5),
        p99_ns: at(0.99),
        max_ns: late.last().copied().unwrap_or(0),
    }
}

/// The probe's verdict against the rate loop's period: a wake-up late by a quarter period
/// eats the step's slack; by a whole one, a deadline is missed.
pub fn latency_verdict(probe: &Probe, period_ns: u64, core: Option<usize>, priority: u8) -> Check {
    let status = if probe.max_ns <= period_ns / 4 {
        Status::Pass
    } else if probe.max_ns <= period_ns {
        Status::Warn
    } else {
        Status::Fail
    };
    check(
        "latency.probe",
        status,
        format!(
            "{} wake-ups every {:.2} ms on core {} at SCHED_FIFO {priority}: late by p50 {:.1} µs, p99 {:.1} µs, max {:.1} µs (the rate loop's period: {:.0} µs)",
            probe.samples,
            period_ns as f64 * 1e-6,
            core.map_or("any".to_owned(), |c| c.to_string()),
            probe.p50_ns as f64 * 1e-3,
            probe.p99_ns as f64 * 1e-3,
            probe.max_ns as f64 * 1e-3,
            period_ns as f64 * 1e-3
        ),
        "see the kernel, cores and governor checks above: a PREEMPT_RT kernel, isolated chain cores and the performance governor bound the wake-up latency",
    )
}

/// `rtflight check-config`'s verdict on the configuration.
fn config_check(loaded: &Result<Config, String>) -> Check {
    match loaded {
        Ok(config) => {
            let advice = config.advisories();
            check(
                "config.check",
                if advice.is_empty() {
                    Status::Pass
                } else {
                    Status::Warn
                },
                if advice.is_empty() {
                    format!("{}: ok", config.file)
                } else {
                    format!("{}: {}", config.file, advice.join("; "))
                },
                "follow the advice above (rtflight check-config FILE prints it too)",
            )
        }
        Err(e) => check(
            "config.check",
            Status::Fail,
            e.clone(),
            "correct the configuration (rtflight check-config FILE); the checks that need it were skipped",
        ),
    }
}

/// The name of `uid` (`getpwuid`), or `uid N`.
fn user_name(uid: u32) -> String {
    // SAFETY: getpwuid returns a pointer into static storage or null; read at once.
    let pw = unsafe { libc::getpwuid(uid) };
    if pw.is_null() {
        return format!("uid {uid}");
    }
    // SAFETY: a non-null passwd has a NUL-terminated pw_name.
    unsafe { std::ffi::CStr::from_ptr((*pw).pw_name) }
        .to_string_lossy()
        .into_owned()
}

/// The configuration, or every error it has (as `rtflight check-config` lists them).
fn load_listing_every_error(file: Option<&Path>) -> Result<Config, String> {
    let Some(f) = file else {
        return Config::embedded_default().map_err(|e| e.to_string());
    };
    let name = f.display().to_string();
    let text = std::fs::read_to_string(f).map_err(|e| format!("{name}: cannot read: {e}"))?;
    match Config::read_past_errors(&text, &name) {
        (Some(config), errors) if errors.is_empty() => Ok(config),
        (_, errors) => Err(errors
            .iter()
            .map(ToString::to_string)
            .collect::<Vec<_>>()
            .join("; ")),
    }
}

/// Every check, in report order.
pub fn checks(host: &Host, loaded: &Result<Config, String>, probe_seconds: f64) -> Vec<Check> {
    let mut out = vec![
        config_check(loaded),
        preempt_rt(host),
        rt_throttling(host),
        timers(host),
        clocksource(host),
        irqbalance(host),
        dev_shm(host),
    ];
    // SAFETY: getuid never fails.
    let uid = unsafe { libc::getuid() };
    let user = user_name(uid);
    out.push(remove_ipc(host, uid, &user));
    if let Ok(config) = loaded {
        out.push(cores(host, config));
        out.push(isolation(host, config));
        out.push(governor(host, config));
        out.push(swap(host, config));
        out.push(sched_fifo(host, config));
        out.push(memlock(host, config));
        out.push(serial_ports(config));
        let rate_hz = config
            .schedule
            .IMU_GYRO_RATEMAX
            .min(config.schedule.physics_hz)
            .max(1);
        let period_ns = 1_000_000_000 / u64::from(rate_hz);
        let placement = config.placement(Role::Attitude);
        // A core the machine lacks is reported above; the probe then runs unpinned.
        let online = host
            .trimmed("/sys/devices/system/cpu/online")
            .and_then(|s| parse_cpu_list(&s))
            .unwrap_or_default();
        let core = placement.core.filter(|c| online.contains(c));
        let probe = run_probe(core, placement.priority, period_ns, probe_seconds);
        out.push(latency_verdict(&probe, period_ns, core, placement.priority));
    }
    out
}

pub fn run(args: &DoctorArgs) -> Result<ExitCode, String> {
    if !(args.probe_seconds > 0.0 && args.probe_seconds <= 600.0) {
        return Err(format!(
            "--probe-seconds {} is outside (0, 600]",
            args.probe_seconds
        ));
    }
    let loaded = load_listing_every_error(args.config.as_deref());
    let host = Host::this_machine();
    let report = checks(&host, &loaded, args.probe_seconds);
    if args.json {
        let checks: Vec<serde_json::Value> = report
            .iter()
            .map(|c| {
                serde_json::json!({
                    "name": c.name,
                    "status": c.status.name(),
                    "measured": c.measured,
                    "fix": c.fix,
                })
            })
            .collect();
        println!("{}", serde_json::json!({ "checks": checks }));
    } else {
        for c in &report {
            println!("{:<4}  {:<24} {}", c.status.name(), c.name, c.measured);
            if !c.fix.is_empty() {
                println!("      {:<24} fix: {}", "", c.fix);
            }
        }
    }
    let failed = report.iter().any(|c| c.status == Status::Fail);
    Ok(if failed {
        ExitCode::from(1)
    } else {
        ExitCode::SUCCESS
    })
}

#[cfg(test)]
mod tests;
