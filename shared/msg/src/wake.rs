//! Waiting on a wake-up: a semaphore listener ([`crate::Ipc`]) with a timeout.
//!
//! iceoryx2's semaphore event has no descriptor to poll and no real timed wait (with the
//! monotonic clock its `timed_wait` spins on `sched_yield`, then polls with sleeps: a busy
//! wait, which a stack with fewer cores than processes cannot afford). So a wait blocks in
//! `sem_wait` (`blocking_wait`), and an alarm thread interrupts it when the timeout passes: it
//! sleeps to the deadline the wait armed and sends the waiting thread a signal, which makes
//! `sem_wait` return `EINTR`. A stop request (SIGTERM) interrupts it the same way.
//!
//! The alarm costs the wait no syscall: arming and disarming are atomic stores. The alarm
//! thread wakes about once per timeout while the loop runs (each wait moves the deadline on),
//! and signals only a wait that is still blocked at its deadline.

use crate::IpcError;
use iceoryx2::port::listener::Listener;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::thread::JoinHandle;
use std::time::Duration;

/// The signal that ends a timed-out wait: the first real-time signal glibc leaves free.
fn alarm_signal() -> libc::c_int {
    libc::SIGRTMIN()
}

/// How often the alarm repeats its signal while the wait it fired for has not noticed: the
/// signal can land between the wait's last look and its `sem_wait`, and is then lost.
const RESIGNAL_NS: u64 = 1_000_000;
/// How long the alarm thread sleeps while no wait is armed and none was yet [ns]: a wait
/// armed meanwhile with an earlier deadline wakes it (see [`Alarm::arm`]).
const IDLE_NS: u64 = 1_000_000_000;

fn now_ns() -> u64 {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: `ts` is a valid, writable timespec; CLOCK_MONOTONIC always exists on Linux.
    unsafe { libc::clock_gettime(libc::CLOCK_MONOTONIC, &mut ts) };
    ts.tv_sec as u64 * 1_000_000_000 + ts.tv_nsec as u64
}

extern "C" fn on_alarm(_: libc::c_int) {}

/// Installs the alarm signal's handler once per process: it does nothing (the interrupted
/// `sem_wait` is the point). Without `SA_RESTART`: with it, the kernel restarts the futex
/// wait under `sem_wait`, and the wait never ends (measured). A stray alarm (one that lands
/// just after its wait ended) can interrupt another blocking call with `EINTR`, as the stop
/// signals can ([`crate`] users already retry those).
fn install_alarm_handler() -> Result<(), IpcError> {
    static INSTALLED: std::sync::OnceLock<Result<(), String>> = std::sync::OnceLock::new();
    INSTALLED
        .get_or_init(|| {
            // SAFETY: a zeroed sigaction with a handler that does nothing (async-signal-safe).
            unsafe {
                let mut sa: libc::sigaction = core::mem::zeroed();
                sa.sa_sigaction = on_alarm as *const () as usize;
                sa.sa_flags = 0;
                libc::sigemptyset(&mut sa.sa_mask);
                if libc::sigaction(alarm_signal(), &sa, core::ptr::null_mut()) != 0 {
                    return Err(format!("sigaction: {}", std::io::Error::last_os_error()));
                }
            }
            Ok(())
        })
        .clone()
        .map_err(|reason| IpcError {
            service: String::new(),
            reason,
        })
}

/// Why the alarm thread could not take the loop's scheduling.
#[derive(Debug)]
pub struct SchedulingError {
    /// The call that failed.
    pub call: &'static str,
    /// What the kernel said.
    pub source: std::io::Error,
}

impl core::fmt::Display for SchedulingError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        write!(f, "{}: {}", self.call, self.source)
    }
}

impl std::error::Error for SchedulingError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        Some(&self.source)
    }
}

/// What the waiting thread and its alarm thread share.
struct AlarmState {
    /// CLOCK_MONOTONIC deadline of the armed wait [ns]; 0: none armed.
    deadline_ns: AtomicU64,
    /// Where the alarm thread sleeps to [ns].
    sleeping_until_ns: AtomicU64,
    /// The last wait's timeout [ns]: how long the alarm thread sleeps when it finds no wait
    /// armed (the loop is between two waits), so that the next wait's deadline, a timeout
    /// from a later now, lies past its sleep and need not wake it.
    last_timeout_ns: AtomicU64,
    stop: AtomicBool,
    /// The waiting thread.
    pid: libc::pid_t,
    tid: libc::pid_t,
}

/// The alarm of one waiting thread.
struct Alarm {
    state: Arc<AlarmState>,
    thread: Option<JoinHandle<()>>,
}

impl Alarm {
    /// An alarm for the calling thread.
    fn new() -> Result<Self, IpcError> {
        install_alarm_handler()?;
        // SAFETY: getpid and gettid cannot fail.
        let (pid, tid) = unsafe { (libc::getpid(), libc::gettid()) };
        let state = Arc::new(AlarmState {
            deadline_ns: AtomicU64::new(0),
            sleeping_until_ns: AtomicU64::new(0),
            last_timeout_ns: AtomicU64::new(IDLE_NS),
            stop: AtomicBool::new(false),
            pid,
            tid,
        });
        let shared = Arc::clone(&state);
        // The alarm thread takes no signal (a stop request goes to the waiting thread): it
        // starts with every signal blocked.
        // SAFETY: sigset operations on locals; the old mask is restored right after the spawn.
        let mut all: libc::sigset_t = unsafe { core::mem::zeroed() };
        let mut old: libc::sigset_t = unsafe { core::mem::zeroed() };
        unsafe {
            libc::sigfillset(&mut all);
            libc::pthread_sigmask(libc::SIG_BLOCK, &all, &mut old);
        }
        let spawned = std::thread::Builder::new()
            .name("rtflight-alarm".to_owned())
            .stack_size(64 * 1024)
            .spawn(move || run_alarm(&shared));
        // SAFETY: restores the mask saved above.
        unsafe { libc::pthread_sigmask(libc::SIG_SETMASK, &old, core::ptr::null_mut()) };
        let thread = spawned.map_err(|e| IpcError {
            service: String::new(),
            reason: format!("cannot start the wake-up alarm thread: {e}"),
        })?;
        Ok(Self {
            state,
            thread: Some(thread),
        })
    }

    /// Arms the alarm for `timeout_ns` from `now_ns`; wakes the alarm thread only if it sleeps
    /// past that deadline.
    fn arm(&self, now_ns: u64, timeout_ns: u64) {
        let deadline_ns = now_ns.saturating_add(timeout_ns);
        self.state
            .last_timeout_ns
            .store(timeout_ns, Ordering::Relaxed);
        self.state.deadline_ns.store(deadline_ns, Ordering::SeqCst);
        if self.state.sleeping_until_ns.load(Ordering::SeqCst) > deadline_ns
            && let Some(t) = &self.thread
        {
            t.thread().unpark();
        }
    }

    fn disarm(&self) {
        self.state.deadline_ns.store(0, Ordering::SeqCst);
    }

    /// The alarm thread's pthread.
    fn pthread(&self) -> Option<libc::pthread_t> {
        use std::os::unix::thread::JoinHandleExt;
        self.thread.as_ref().map(|t| t.as_pthread_t())
    }
}

/// The real-time priority of a real-time loop's alarm thread: the lowest.
pub const ALARM_PRIORITY: libc::c_int = 1;

/// How an alarm thread is scheduled: policy, priority and the cores it may run on.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct AlarmScheduling {
    /// `SCHED_OTHER`, `SCHED_FIFO`, …
    pub policy: libc::c_int,
    /// Its real-time priority (0 at `SCHED_OTHER`).
    pub priority: libc::c_int,
    /// The cores it may run on.
    pub cores: Vec<usize>,
}

impl Drop for Alarm {
    fn drop(&mut self) {
        self.state.stop.store(true, Ordering::SeqCst);
        if let Some(t) = self.thread.take() {
            t.thread().unpark();
            let _ = t.join();
        }
    }
}

/// The alarm thread: sleeps to the armed deadline, and signals the waiting thread while it is
/// still armed past it.
fn run_alarm(state: &AlarmState) {
    while !state.stop.load(Ordering::SeqCst) {
        let deadline = state.deadline_ns.load(Ordering::SeqCst);
        let now = now_ns();
        let until = if deadline == 0 {
            now.saturating_add(state.last_timeout_ns.load(Ordering::Relaxed))
        } else if now >= deadline {
            // SAFETY: signals a thread of this process (it outlives the alarm, which it owns).
            unsafe { libc::syscall(libc::SYS_tgkill, state.pid, state.tid, alarm_signal()) };
            now + RESIGNAL_NS
        } else {
            deadline
        };
        state.sleeping_until_ns.store(until, Ordering::SeqCst);
        // A wait armed after the load above with an earlier deadline either sees the new
        // sleeping time and unparks, or is seen here.
        if state.deadline_ns.load(Ordering::SeqCst) != deadline {
            continue;
        }
        std::thread::park_timeout(Duration::from_nanos(until.saturating_sub(now)));
    }
}

/// A wake-up listener and its alarm: every wait on a wake-up goes through [`Wake::wait`].
///
/// A wake-up is a hint that samples are there: [`Wake::wait`] decides from the samples, not
/// from the notification, whether to block. It first takes the last notification (an atomic
/// exchange, no syscall), then looks for samples, and only then blocks; iceoryx2's
/// `blocking_wait` returns at once if a notification came in between (its state NOTIFIED).
/// Unlike the Unix-socket event's datagram, a semaphore's count cannot be read behind the
/// state's back, so no notification is lost.
pub struct Wake {
    listener: Listener<crate::Ipc>,
    alarm: Alarm,
}

impl Wake {
    /// Waits on `listener` from the calling thread (the alarm signals that thread).
    pub fn new(listener: Listener<crate::Ipc>) -> Result<Self, IpcError> {
        Ok(Self {
            listener,
            alarm: Alarm::new()?,
        })
    }

    /// The listener.
    pub fn listener(&self) -> &Listener<crate::Ipc> {
        &self.listener
    }

    /// Gives the alarm thread `SCHED_FIFO` at [`ALARM_PRIORITY`] when the calling thread runs
    /// at a real-time policy. A loop calls it once it has taken its own placement (a process
    /// takes its core and priority at the end of its start-up, after its `Wake` exists).
    /// Spawned before that, the alarm thread would stay at `SCHED_OTHER`, and a loaded machine
    /// would delay the timeouts it ends (the heartbeat, the actuator's stale-command failsafe)
    /// behind ordinary work. At the lowest real-time priority it never preempts a loop — its
    /// wake-ups about once per timeout nearly always find the wait moved on.
    ///
    /// It keeps every core the process may use, not only its loop's: with the loop's core
    /// taken by higher-priority work the alarm would be held back too, and the starved loop,
    /// blocked in its wait without a heartbeat, would look hung to the supervisor.
    pub fn follow_caller_scheduling(&self) -> Result<(), SchedulingError> {
        let Some(alarm) = self.alarm.pthread() else {
            return Ok(());
        };
        // SAFETY: reads the calling thread's scheduling into locals, and sets the alarm
        // thread's, which lives as long as `self`.
        unsafe {
            let mut policy = 0;
            let mut param: libc::sched_param = core::mem::zeroed();
            let rc = libc::pthread_getschedparam(libc::pthread_self(), &mut policy, &mut param);
            if rc != 0 {
                return Err(SchedulingError {
                    call: "pthread_getschedparam",
                    source: std::io::Error::from_raw_os_error(rc),
                });
            }
            if policy == libc::SCHED_FIFO || policy == libc::SCHED_RR {
                param.sched_priority = ALARM_PRIORITY;
                let rc = libc::pthread_setschedparam(alarm, libc::SCHED_FIFO, &param);
                if rc != 0 {
                    return Err(SchedulingError {
                        call: "pthread_setschedparam",
                        source: std::io::Error::from_raw_os_error(rc),
                    });
                }
            }
        }
        Ok(())
    }

    /// How the alarm thread is scheduled now.
    pub fn alarm_scheduling(&self) -> Option<AlarmScheduling> {
        let alarm = self.alarm.pthread()?;
        // SAFETY: reads the alarm thread's scheduling and affinity into locals.
        unsafe {
            let mut policy = 0;
            let mut param: libc::sched_param = core::mem::zeroed();
            if libc::pthread_getschedparam(alarm, &mut policy, &mut param) != 0 {
                return None;
            }
            let mut set: libc::cpu_set_t = core::mem::zeroed();
            let size = core::mem::size_of::<libc::cpu_set_t>();
            if libc::pthread_getaffinity_np(alarm, size, &mut set) != 0 {
                return None;
            }
            let cores = (0..libc::CPU_SETSIZE as usize)
                .filter(|&c| libc::CPU_ISSET(c, &set))
                .collect();
            Some(AlarmScheduling {
                policy,
                priority: param.sched_priority,
                cores,
            })
        }
    }

    /// Waits until `pending` holds, the listener is notified, or `timeout` passes (or a
    /// signal arrives); returns whether there is something to look at: `pending` held or a
    /// notification came.
    ///
    /// `pending` must say whether any sample the caller takes after the wait is unread, and
    /// must cover every publisher that notifies this listener. A notification without a
    /// sample wakes a blocked wait, but is not looked for before blocking.
    pub fn wait(&self, timeout: Duration, pending: impl FnOnce() -> bool) -> bool {
        // The last wake-up's notification, and the notification state back to IDLE.
        let _ = self.listener.try_wait(|_| {});
        if pending() {
            return true;
        }
        let timeout_ns = u64::try_from(timeout.as_nanos()).unwrap_or(u64::MAX / 2);
        self.alarm.arm(now_ns(), timeout_ns.max(1));
        // Err: interrupted by the alarm (the timeout) or by a stop request.
        let woke = self.listener.blocking_wait(|_| {}).is_ok();
        self.alarm.disarm();
        woke
    }
}
