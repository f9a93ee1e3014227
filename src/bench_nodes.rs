//! Raw baselines for `rtflight bench latency`: token rings of separate processes over plain
//! iceoryx2 — its default `ipc::Service`, whose event wakes a listener with a datagram on a
//! Unix-domain socket, waited on with `epoll` (iceoryx2's WaitSet without its allocations);
//! publish + notify + wake-up with the stack's service settings, looking for unread samples
//! before blocking as the stack does — a UDP loopback ping-pong, and the physical floor of a
//! wake-up: two processes ping-ponging on a futex in shared memory. Helper processes are this
//! binary's hidden `__bench-node` subcommand.

use clap::{Args, ValueEnum};
use hdrhistogram::Histogram;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
use rtflight_msg as msg;
use rtflight_msg::{Header, Progress};
use rtflight_runtime::clock::monotonic_ns;
use rtflight_runtime::signals;
use rtflight_runtime::telemetry::new_histogram;
use std::io::{BufRead, BufReader};
use std::net::UdpSocket;
use std::process::{Child, Command, ExitCode, Stdio};
use std::time::{Duration, Instant};

/// Placement and length of a baseline run.
#[derive(Debug, Clone, Copy)]
pub struct RingConfig {
    /// Processes in the ring (2 = ping-pong).
    pub nodes: usize,
    /// Core for every process.
    pub core: Option<usize>,
    /// SCHED_FIFO priority for every process (0 = SCHED_OTHER).
    pub priority: u8,
    /// How long to measure.
    pub duration: Duration,
    /// `Some(period)`: inject each lap on an absolute deadline every `period`, as the plant
    /// starts each chain, so that every lap starts from an idle core as the stack's do;
    /// `None`: back to back, the next lap as soon as the last one is in.
    pub pace: Option<Duration>,
}

/// Round-trip measurements.
pub struct RingResult {
    /// Lap time [ns].
    pub lap: Histogram<u64>,
    /// Lap / hops [ns].
    pub one_way: Histogram<u64>,
    /// Context switches of every process of the ring per lap (iceoryx2 ring only): the
    /// kernel work of a lap, counted rather than timed, so a noisy machine does not blur it.
    pub context_switches_per_lap: Option<f64>,
}

/// Context switches (voluntary and involuntary) of process `pid` so far, from /proc.
fn context_switches_of(pid: u32) -> Option<u64> {
    let status = std::fs::read_to_string(format!("/proc/{pid}/status")).ok()?;
    let field = |name: &str| {
        status
            .lines()
            .find_map(|l| l.strip_prefix(name))
            .and_then(|v| v.trim().parse::<u64>().ok())
    };
    Some(field("voluntary_ctxt_switches:")? + field("nonvoluntary_ctxt_switches:")?)
}

/// Context switches of the calling thread so far.
fn thread_context_switches() -> u64 {
    // SAFETY: `usage` is written by the kernel.
    let mut usage: libc::rusage = unsafe { core::mem::zeroed() };
    // SAFETY: valid pointer.
    if unsafe { libc::getrusage(libc::RUSAGE_THREAD, &mut usage) } != 0 {
        return 0;
    }
    (usage.ru_nvcsw.max(0) + usage.ru_nivcsw.max(0)) as u64
}

/// Context switches of `children` so far; `None` if one cannot be read.
fn children_context_switches(children: &[Child]) -> Option<u64> {
    children.iter().map(|c| context_switches_of(c.id())).sum()
}

/// Which baseline a helper runs.
#[derive(ValueEnum, Debug, Clone, Copy, PartialEq, Eq)]
pub enum NodeKind {
    /// A forwarding node of an iceoryx2 ring.
    Iceoryx,
    /// A UDP echo server.
    Udp,
    /// The far end of a futex ping-pong.
    Futex,
}

/// Options of the hidden `__bench-node` subcommand.
#[derive(Args, Debug, Clone)]
pub struct NodeArgs {
    /// Baseline.
    #[arg(value_enum)]
    pub kind: NodeKind,
    /// Namespace of the ring's services.
    #[arg(long, default_value = "bench")]
    pub vehicle: String,
    /// Position in the ring (1…nodes−1).
    #[arg(long, default_value_t = 1)]
    pub index: usize,
    /// Processes in the ring.
    #[arg(long, default_value_t = 2)]
    pub nodes: usize,
    /// Core (−1: none).
    #[arg(long, default_value_t = -1, allow_hyphen_values = true)]
    pub core: i64,
    /// SCHED_FIFO priority.
    #[arg(long, default_value_t = 0)]
    pub priority: u8,
    /// The futex ping-pong's shared file.
    #[arg(long)]
    pub path: Option<std::path::PathBuf>,
}

fn placement(core: Option<usize>, priority: u8) -> rtflight_config::Placement {
    rtflight_config::Placement {
        core,
        priority,
        busy_poll: false,
    }
}

struct RingPorts {
    input: Subscriber<ipc::Service, Progress, ()>,
    output: Publisher<ipc::Service, Progress, ()>,
    wake: RawWake,
    next: iceoryx2::port::notifier::Notifier<ipc::Service>,
}

impl RingPorts {
    /// The newest token waiting, with when it was taken.
    fn take(&self) -> Option<(Header, u64)> {
        let mut newest = None;
        while let Ok(Some(sample)) = self.input.receive() {
            newest = Some(sample.header);
        }
        newest.map(|h| (h, monotonic_ns()))
    }

    fn has_unread(&self) -> bool {
        self.input.has_samples().unwrap_or(false)
    }
}

/// A wake-up of iceoryx2's `ipc::Service`: its listener's socket waited on with `epoll`.
///
/// Each wait first drains the listener (the datagram of the last wake-up, and a NOTIFIED state
/// left behind by iceoryx2 0.10's race between a drain and a notifier), then looks for
/// samples, and only then blocks: a notifier caught in the drain published its sample before
/// it notified, so the look finds it.
struct RawWake {
    listener: iceoryx2::port::listener::Listener<ipc::Service>,
    epoll: std::os::fd::OwnedFd,
}

impl RawWake {
    fn new(listener: iceoryx2::port::listener::Listener<ipc::Service>) -> Result<Self, String> {
        use std::os::fd::FromRawFd;
        let err = |what: &str| format!("{what}: {}", std::io::Error::last_os_error());
        // SAFETY: epoll_create1 returns a new descriptor (or -1), owned from here on.
        let raw = unsafe { libc::epoll_create1(libc::EPOLL_CLOEXEC) };
        if raw < 0 {
            return Err(err("epoll_create1"));
        }
        // SAFETY: `raw` is a fresh descriptor nobody else owns.
        let epoll = unsafe { std::os::fd::OwnedFd::from_raw_fd(raw) };
        let mut event = libc::epoll_event {
            events: libc::EPOLLIN as u32,
            u64: 0,
        };
        // SAFETY: both descriptors are open (the listener's lives as long as `self`).
        let added = unsafe {
            let fd = listener.file_descriptor().native_handle();
            libc::epoll_ctl(raw, libc::EPOLL_CTL_ADD, fd, &mut event)
        };
        if added < 0 {
            return Err(err("epoll_ctl"));
        }
        Ok(Self { listener, epoll })
    }

    fn wait(&self, timeout: Duration, pending: impl FnOnce() -> bool) {
        use std::os::fd::AsRawFd;
        let _ = self.listener.try_wait(|_| {});
        if pending() {
            return;
        }
        let ms = timeout.as_nanos().div_ceil(1_000_000).min(i32::MAX as u128) as i32;
        let mut event = libc::epoll_event { events: 0, u64: 0 };
        // SAFETY: one event into a local; the epoll descriptor is open.
        unsafe { libc::epoll_wait(self.epoll.as_raw_fd(), &mut event, 1, ms) };
    }
}

fn ring_ports(
    node: &Node<ipc::Service>,
    vehicle: &str,
    index: usize,
    nodes: usize,
) -> Result<RingPorts, String> {
    let e = |e: msg::IpcError| e.to_string();
    let next = (index + 1) % nodes;
    let role = |i: usize| format!("ring/{i}");
    let wake = |i: usize| format!("ringwake/{i}");
    let input = msg::open_pubsub::<Progress, _>(node, vehicle, &role(index))
        .map_err(e)?
        .subscriber_builder()
        .buffer_size(1)
        .create()
        .map_err(|e| format!("{}: {e:?}", role(index)))?;
    let output = msg::open_pubsub::<Progress, _>(node, vehicle, &role(next))
        .map_err(e)?
        .publisher_builder()
        .max_loaned_samples(msg::MAX_LOANED)
        .create()
        .map_err(|e| format!("{}: {e:?}", role(next)))?;
    let listener = RawWake::new(event_listener(node, vehicle, &wake(index))?)?;
    let next = event_notifier(node, vehicle, &wake(next))?;
    Ok(RingPorts {
        input,
        output,
        wake: listener,
        next,
    })
}

fn event_service(
    node: &Node<ipc::Service>,
    vehicle: &str,
    suffix: &str,
) -> Result<iceoryx2::service::port_factory::event::PortFactory<ipc::Service>, String> {
    msg::open_event(node, vehicle, suffix).map_err(|e| e.to_string())
}

fn event_listener(
    node: &Node<ipc::Service>,
    vehicle: &str,
    suffix: &str,
) -> Result<iceoryx2::port::listener::Listener<ipc::Service>, String> {
    event_service(node, vehicle, suffix)?
        .listener_builder()
        .create()
        .map_err(|e| format!("{suffix}: {e:?}"))
}

fn event_notifier(
    node: &Node<ipc::Service>,
    vehicle: &str,
    suffix: &str,
) -> Result<iceoryx2::port::notifier::Notifier<ipc::Service>, String> {
    event_service(node, vehicle, suffix)?
        .notifier_builder()
        .create()
        .map_err(|e| format!("{suffix}: {e:?}"))
}

fn spawn_helper(args: &[String]) -> Result<Child, String> {
    let exe = std::env::current_exe().map_err(|e| e.to_string())?;
    Command::new(exe)
        .arg("__bench-node")
        .args(args)
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::inherit())
        .spawn()
        .map_err(|e| format!("cannot start a benchmark helper: {e}"))
}

fn stop(children: &mut [Child]) {
    for c in children.iter() {
        // SAFETY: kill(2) on our own helper.
        unsafe { libc::kill(c.id() as i32, libc::SIGTERM) };
    }
    for c in children.iter_mut() {
        let _ = c.wait();
    }
}

/// Waits for each helper to print "ready".
fn wait_ready(children: &mut [Child]) -> Result<Vec<String>, String> {
    let mut lines = Vec::new();
    for c in children.iter_mut() {
        let out = c.stdout.take().ok_or("helper without stdout")?;
        let mut line = String::new();
        BufReader::new(out)
            .read_line(&mut line)
            .map_err(|e| e.to_string())?;
        if !line.starts_with("ready") {
            return Err(format!("benchmark helper failed to start: {line:?}"));
        }
        lines.push(line.trim().to_owned());
    }
    Ok(lines)
}

/// A token ring of `config.nodes` processes over iceoryx2; this process is node 0.
pub fn iceoryx_ring(config: &RingConfig) -> Result<RingResult, String> {
    let vehicle = format!("bench{}", std::process::id());
    let mut children = Vec::new();
    let core = config.core.map_or(-1, |c| c as i64);
    for index in 1..config.nodes {
        children.push(spawn_helper(&[
            "iceoryx".into(),
            "--vehicle".into(),
            vehicle.clone(),
            "--index".into(),
            index.to_string(),
            "--nodes".into(),
            config.nodes.to_string(),
            "--core".into(),
            core.to_string(),
            "--priority".into(),
            config.priority.to_string(),
        ])?);
    }
    let result = (|| {
        wait_ready(&mut children)?;
        let helpers_before = children_context_switches(&children);
        let handle = std::thread::spawn({
            let config = *config;
            let vehicle = vehicle.clone();
            move || run_injector(&vehicle, &config)
        });
        let (mut result, laps, injector_switches) = handle
            .join()
            .map_err(|_| "the injector panicked".to_owned())??;
        let helpers = children_context_switches(&children)
            .zip(helpers_before)
            .map(|(after, before)| after.saturating_sub(before));
        result.context_switches_per_lap =
            helpers.map(|h| (h + injector_switches) as f64 / laps.max(1) as f64);
        Ok(result)
    })();
    stop(&mut children);
    if let Ok(node) = msg::create_node_of::<ipc::Service>(&vehicle, "rtflight-bench-cleanup") {
        node.try_cleanup_dead_nodes();
    }
    remove_domain_file(&vehicle);
    result
}

/// Removes iceoryx2's one persistent file of this benchmark's private (per-pid) domain, once
/// every node of it is gone, so repeated benchmarks leave nothing in /dev/shm.
fn remove_domain_file(vehicle: &str) {
    msg::remove_shm_files(vehicle, msg::ShmFiles::Management);
}

/// The ring's node 0: injects the token and times its laps; returns the laps' figures, the
/// laps run (warm-up included) and this thread's context switches over them.
fn run_injector(vehicle: &str, config: &RingConfig) -> Result<(RingResult, u64, u64), String> {
    rtflight_runtime::realtime::apply(
        "rtflight bench latency",
        &placement(config.core, config.priority),
        false,
    );
    let node = msg::create_node_of::<ipc::Service>(vehicle, "rtflight-bench-ring0")
        .map_err(|e| e.to_string())?;
    let ports = ring_ports(&node, vehicle, 0, config.nodes)?;
    let mut lap = new_histogram();
    let mut one_way = new_histogram();
    let end = Instant::now() + config.duration;
    let mut sequence = 0u64;
    let warmup = 100;
    let mut cadence = Cadence::new(config.pace);
    let switches_before = thread_context_switches();
    while Instant::now() < end || sequence < warmup + 10 {
        sequence += 1;
        cadence.wait();
        let start = monotonic_ns();
        let header = Header {
            sequence,
            origin_wall_ns: start,
            publish_wall_ns: start,
            ..Header::default()
        };
        msg::send(&ports.output, header, &()).map_err(|e| format!("{e:?}"))?;
        let _ = ports.next.notify();
        // Wait for the token to come round.
        let back = loop {
            ports
                .wake
                .wait(Duration::from_secs(1), || ports.has_unread());
            if let Some((h, received)) = ports.take()
                && h.sequence == sequence
            {
                break received;
            }
            if Instant::now() > end + Duration::from_secs(5) {
                return Err("the iceoryx2 ring lost its token".to_owned());
            }
        };
        if sequence > warmup {
            let t = back.saturating_sub(start).max(1);
            lap.saturating_record(t);
            one_way.saturating_record((t / config.nodes as u64).max(1));
        }
    }
    let switches = thread_context_switches().saturating_sub(switches_before);
    Ok((
        RingResult {
            lap,
            one_way,
            context_switches_per_lap: None,
        },
        sequence,
        switches,
    ))
}

/// When each lap starts: back to back (at once), or on an absolute deadline every period, as
/// the plant starts each chain, so that every lap starts from an idle core as the stack's do.
struct Cadence {
    period_ns: Option<u64>,
    deadline_ns: u64,
}

impl Cadence {
    fn new(pace: Option<Duration>) -> Self {
        Self {
            period_ns: pace.map(|p| p.as_nanos() as u64),
            deadline_ns: monotonic_ns(),
        }
    }

    /// Sleeps until the next deadline not yet past (a late wake-up skips cycles, as
    /// cyclictest does); returns at once when back to back.
    fn wait(&mut self) {
        let Some(period) = self.period_ns else {
            return;
        };
        let now = monotonic_ns();
        self.deadline_ns += period;
        while self.deadline_ns < now {
            self.deadline_ns += period;
        }
        rtflight_runtime::clock::sleep_until_ns(self.deadline_ns);
    }
}

/// Records a ping-pong round trip that started at `start` (CLOCK_MONOTONIC): the lap, and
/// half of it as the one-way hop.
fn record_round_trip(lap: &mut Histogram<u64>, one_way: &mut Histogram<u64>, start: u64) {
    let t = monotonic_ns().saturating_sub(start).max(1);
    lap.saturating_record(t);
    one_way.saturating_record((t / 2).max(1));
}

/// UDP loopback ping-pong with an echo helper process.
pub fn udp_ping_pong(config: &RingConfig) -> Result<RingResult, String> {
    let core = config.core.map_or(-1, |c| c as i64);
    let mut children = vec![spawn_helper(&[
        "udp".into(),
        "--core".into(),
        core.to_string(),
        "--priority".into(),
        config.priority.to_string(),
    ])?];
    let result = (|| {
        let lines = wait_ready(&mut children)?;
        let port: u16 = lines[0]
            .split_whitespace()
            .nth(1)
            .and_then(|p| p.parse().ok())
            .ok_or("helper gave no port")?;
        let config = *config;
        std::thread::spawn(move || -> Result<RingResult, String> {
            rtflight_runtime::realtime::apply(
                "rtflight bench latency",
                &placement(config.core, config.priority),
                false,
            );
            let socket = UdpSocket::bind("127.0.0.1:0").map_err(|e| e.to_string())?;
            socket
                .connect(("127.0.0.1", port))
                .map_err(|e| e.to_string())?;
            socket
                .set_read_timeout(Some(Duration::from_secs(2)))
                .map_err(|e| e.to_string())?;
            let mut lap = new_histogram();
            let mut one_way = new_histogram();
            let buf = [0u8; 64];
            let mut back = [0u8; 64];
            let end = Instant::now() + config.duration;
            let mut n = 0u64;
            while Instant::now() < end || n < 110 {
                n += 1;
                let start = monotonic_ns();
                socket.send(&buf).map_err(|e| e.to_string())?;
                socket
                    .recv(&mut back)
                    .map_err(|e| format!("UDP echo: {e}"))?;
                if n > 100 {
                    record_round_trip(&mut lap, &mut one_way, start);
                }
            }
            Ok(RingResult {
                lap,
                one_way,
                context_switches_per_lap: None,
            })
        })
        .join()
        .map_err(|_| "the UDP client panicked".to_owned())?
    })();
    stop(&mut children);
    result
}

/// One 32-bit word of a shared file mapped into this process: the futex both ends of the
/// ping-pong wait on. Odd values are pings, the even value after each is its pong.
struct SharedWord {
    ptr: *mut libc::c_void,
}

// SAFETY: the mapping is only ever accessed through the AtomicU32 at its start.
unsafe impl Send for SharedWord {}
// SAFETY: as above; atomics may be shared between threads.
unsafe impl Sync for SharedWord {}

impl SharedWord {
    const LEN: usize = 4096;

    fn map(path: &std::path::Path, create: bool) -> Result<Self, String> {
        let file = std::fs::OpenOptions::new()
            .read(true)
            .write(true)
            .create(create)
            .truncate(create)
            .open(path)
            .map_err(|e| format!("{}: {e}", path.display()))?;
        if create {
            file.set_len(Self::LEN as u64)
                .map_err(|e| format!("{}: {e}", path.display()))?;
        }
        use std::os::fd::AsRawFd;
        // SAFETY: a fresh shared mapping of a file at least LEN bytes long; the file may be
        // closed afterwards, the mapping stays until munmap in Drop.
        let ptr = unsafe {
            libc::mmap(
                std::ptr::null_mut(),
                Self::LEN,
                libc::PROT_READ | libc::PROT_WRITE,
                libc::MAP_SHARED,
                file.as_raw_fd(),
                0,
            )
        };
        if ptr == libc::MAP_FAILED {
            return Err(format!(
                "mmap {}: {}",
                path.display(),
                std::io::Error::last_os_error()
            ));
        }
        Ok(Self { ptr })
    }

    fn word(&self) -> &std::sync::atomic::AtomicU32 {
        // SAFETY: the mapping is page-aligned, LEN bytes, and lives as long as self.
        unsafe { &*self.ptr.cast::<std::sync::atomic::AtomicU32>() }
    }

    /// Blocks while the word still holds `seen` (at most `timeout`).
    fn wait_while(&self, seen: u32, timeout: Duration) {
        let ts = libc::timespec {
            tv_sec: timeout.as_secs() as libc::time_t,
            tv_nsec: libc::c_long::from(timeout.subsec_nanos() as i32),
        };
        // SAFETY: FUTEX_WAIT on a word of a shared mapping (no PRIVATE flag: the waker is
        // another process).
        unsafe {
            libc::syscall(
                libc::SYS_futex,
                self.word().as_ptr(),
                libc::FUTEX_WAIT,
                seen,
                &ts as *const libc::timespec,
            );
        }
    }

    fn set_and_wake(&self, value: u32) {
        self.word()
            .store(value, std::sync::atomic::Ordering::Release);
        // SAFETY: FUTEX_WAKE of one waiter on the shared word.
        unsafe {
            libc::syscall(libc::SYS_futex, self.word().as_ptr(), libc::FUTEX_WAKE, 1);
        }
    }
}

impl Drop for SharedWord {
    fn drop(&mut self) {
        // SAFETY: unmaps the mapping made in `map`, not used afterwards.
        unsafe {
            libc::munmap(self.ptr, Self::LEN);
        }
    }
}

/// The floor of a wake-up between processes: a futex ping-pong in shared memory with a helper
/// process (the same wait and wake the kernel does for any blocking IPC, without the IPC).
/// Back to back, or paced (`config.pace`) so that each ping wakes a helper that sat idle for
/// a period, as each of the stack's hops does.
pub fn futex_ping_pong(config: &RingConfig) -> Result<RingResult, String> {
    let path = std::path::PathBuf::from(format!(
        "/dev/shm/rtflight-bench-futex-{}",
        std::process::id()
    ));
    let shared = SharedWord::map(&path, true)?;
    let core = config.core.map_or(-1, |c| c as i64);
    let mut children = vec![spawn_helper(&[
        "futex".into(),
        "--core".into(),
        core.to_string(),
        "--priority".into(),
        config.priority.to_string(),
        "--path".into(),
        path.display().to_string(),
    ])?];
    let result = (|| {
        wait_ready(&mut children)?;
        let config = *config;
        std::thread::scope(|scope| {
            scope
                .spawn(|| -> Result<RingResult, String> {
                    rtflight_runtime::realtime::apply(
                        "rtflight bench latency",
                        &placement(config.core, config.priority),
                        false,
                    );
                    let mut lap = new_histogram();
                    let mut one_way = new_histogram();
                    let end = Instant::now() + config.duration;
                    let mut n = 0u32;
                    let mut cadence = Cadence::new(config.pace);
                    while Instant::now() < end || n < 110 {
                        n += 1;
                        cadence.wait();
                        let ping = 2 * n - 1;
                        let start = monotonic_ns();
                        shared.set_and_wake(ping);
                        let deadline = Instant::now() + Duration::from_secs(2);
                        loop {
                            let now = shared.word().load(std::sync::atomic::Ordering::Acquire);
                            if now == ping + 1 {
                                break;
                            }
                            if Instant::now() > deadline {
                                return Err("the futex helper stopped answering".to_owned());
                            }
                            shared.wait_while(now, Duration::from_millis(100));
                        }
                        if n > 100 {
                            record_round_trip(&mut lap, &mut one_way, start);
                        }
                    }
                    Ok(RingResult {
                        lap,
                        one_way,
                        context_switches_per_lap: None,
                    })
                })
                .join()
                .map_err(|_| "the futex client panicked".to_owned())?
        })
    })();
    stop(&mut children);
    drop(shared);
    let _ = std::fs::remove_file(&path);
    result
}

/// The hidden helper: forwards ring tokens, echoes UDP datagrams or answers futex pings,
/// until SIGTERM.
pub fn node_main(args: &NodeArgs) -> Result<ExitCode, String> {
    signals::install();
    iceoryx2::prelude::set_log_level(LogLevel::Error);
    let core = usize::try_from(args.core).ok();
    rtflight_runtime::realtime::apply(
        "rtflight bench node",
        &placement(core, args.priority),
        false,
    );
    match args.kind {
        NodeKind::Iceoryx => {
            let node = msg::create_node_of::<ipc::Service>(
                &args.vehicle,
                &format!("rtflight-bench-ring{}", args.index),
            )
            .map_err(|e| e.to_string())?;
            let ports = ring_ports(&node, &args.vehicle, args.index, args.nodes)?;
            println!("ready");
            while !signals::stop_requested() {
                ports
                    .wake
                    .wait(Duration::from_millis(100), || ports.has_unread());
                if let Some((h, _)) = ports.take() {
                    let _ = msg::send(
                        &ports.output,
                        Header {
                            publish_wall_ns: monotonic_ns(),
                            ..h
                        },
                        &(),
                    );
                    let _ = ports.next.notify();
                }
            }
        }
        NodeKind::Udp => {
            let socket = UdpSocket::bind("127.0.0.1:0").map_err(|e| e.to_string())?;
            socket
                .set_read_timeout(Some(Duration::from_millis(100)))
                .map_err(|e| e.to_string())?;
            let port = socket.local_addr().map_err(|e| e.to_string())?.port();
            println!("ready {port}");
            let mut buf = [0u8; 2048];
            while !signals::stop_requested() {
                if let Ok((n, from)) = socket.recv_from(&mut buf) {
                    let _ = socket.send_to(&buf[..n], from);
                }
            }
        }
        NodeKind::Futex => {
            let path = args.path.as_deref().ok_or("futex: --path is required")?;
            let shared = SharedWord::map(path, false)?;
            println!("ready");
            while !signals::stop_requested() {
                let now = shared.word().load(std::sync::atomic::Ordering::Acquire);
                if now % 2 == 1 {
                    shared.set_and_wake(now + 1);
                } else {
                    shared.wait_while(now, Duration::from_millis(100));
                }
            }
        }
    }
    Ok(ExitCode::SUCCESS)
}
