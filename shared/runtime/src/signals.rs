//! SIGTERM and SIGINT set a flag the loops poll; iceoryx2's own handler is disabled so a
//! stop request is never swallowed (iceoryx2-reference.md §1.1). A supervised process also
//! learns of its supervisor's death: the launcher sets it a parent-death signal (SIGTERM in
//! lockstep, which simply stops it; SIGUSR1 in real time, which marks it orphaned so the
//! flight can end safely, faults.md §2).
//!
//! SIGUSR2 asks for a silent fault: the stage's next step flips one bit of its state
//! ([`rtflight_msg::FaultSignal::Corrupt`]), which only an active standby's divergence
//! check can see.
//!
//! A SIGSEGV sent by another process (a chaos run's `--signal segv`, `kill -SEGV`) kills the
//! process as a memory fault would. Without this, the Rust runtime's own SIGSEGV handler (its
//! stack-overflow guard) takes it, finds no fault address in a guard page, resets the action
//! to the default and returns — and the process runs on until a second one. A real fault still
//! goes to that handler, which reports a stack overflow and lets the fault repeat and kill.

use std::sync::OnceLock;
use std::sync::atomic::{AtomicBool, AtomicI32, Ordering};

static STOP: AtomicBool = AtomicBool::new(false);
static SIGNAL: AtomicI32 = AtomicI32::new(0);
static ORPHANED: AtomicBool = AtomicBool::new(false);
static CORRUPT: AtomicBool = AtomicBool::new(false);
/// The SIGSEGV action before ours (the Rust runtime's stack-overflow guard).
static PREVIOUS_SEGV: OnceLock<libc::sigaction> = OnceLock::new();

/// The signal the launcher asks the kernel to send a real-time child when the launcher dies.
pub const ORPHAN_SIGNAL: i32 = libc::SIGUSR1;

/// Environment variable through which the launcher tells a child its pid.
pub const SUPERVISOR_PID_ENV: &str = "RTFLIGHT_SUPERVISOR_PID";

/// Environment variable naming the signal a supervised child asks the kernel for when its
/// supervisor dies (set by the child itself, so the launcher can spawn without a fork hook).
pub const PARENT_DEATH_SIGNAL_ENV: &str = "RTFLIGHT_PARENT_DEATH_SIGNAL";

extern "C" fn on_signal(signal: libc::c_int) {
    if signal == ORPHAN_SIGNAL {
        ORPHANED.store(true, Ordering::SeqCst);
        return;
    }
    if signal == rtflight_msg::CORRUPT_SIGNAL {
        CORRUPT.store(true, Ordering::SeqCst);
        return;
    }
    SIGNAL.store(signal, Ordering::SeqCst);
    STOP.store(true, Ordering::SeqCst);
}

/// SIGSEGV: sent by a process (`si_code` ≤ 0: SI_USER, SI_TKILL, SI_QUEUE), it kills as a
/// fault would — the default action restored and the signal raised again, delivered once the
/// handler returns; raised by a fault (`si_code` > 0), the previous handler takes it.
extern "C" fn on_segv(signal: libc::c_int, info: *mut libc::siginfo_t, context: *mut libc::c_void) {
    // SAFETY: the kernel passes a valid siginfo_t with SA_SIGINFO; only async-signal-safe
    // calls follow (sigaction, raise) besides a lock-free read of an initialised OnceLock.
    unsafe {
        let sent = info.is_null() || (*info).si_code <= 0;
        let previous = PREVIOUS_SEGV.get().copied();
        let chained = previous.filter(|p| {
            p.sa_flags & libc::SA_SIGINFO != 0
                && p.sa_sigaction != libc::SIG_DFL
                && p.sa_sigaction != libc::SIG_IGN
        });
        match (sent, chained) {
            (false, Some(p)) => {
                let handler: extern "C" fn(libc::c_int, *mut libc::siginfo_t, *mut libc::c_void) =
                    core::mem::transmute(p.sa_sigaction);
                handler(signal, info, context);
            }
            _ => {
                let mut default: libc::sigaction = core::mem::zeroed();
                default.sa_sigaction = libc::SIG_DFL;
                libc::sigemptyset(&mut default.sa_mask);
                libc::sigaction(libc::SIGSEGV, &default, core::ptr::null_mut());
                if sent {
                    // Blocked until this handler returns, then delivered: the default kills.
                    libc::raise(libc::SIGSEGV);
                }
                // A fault with no handler to chain to repeats and kills.
            }
        }
    }
}

/// Installs the handlers (idempotent).
pub fn install() {
    if PREVIOUS_SEGV.get().is_none() {
        // SAFETY: `sa` is fully initialised; `old` receives the previous action.
        unsafe {
            let mut sa: libc::sigaction = core::mem::zeroed();
            sa.sa_sigaction = on_segv as *const () as usize;
            libc::sigemptyset(&mut sa.sa_mask);
            sa.sa_flags = libc::SA_SIGINFO | libc::SA_ONSTACK;
            let mut old: libc::sigaction = core::mem::zeroed();
            if libc::sigaction(libc::SIGSEGV, &sa, &mut old) == 0 {
                let _ = PREVIOUS_SEGV.set(old);
            }
        }
    }
    for signal in [
        libc::SIGTERM,
        libc::SIGINT,
        ORPHAN_SIGNAL,
        rtflight_msg::CORRUPT_SIGNAL,
    ] {
        // SAFETY: `sa` is fully initialised; the handler only stores to atomics, which is
        // async-signal-safe. No SA_RESTART: blocking calls return EINTR so loops notice.
        unsafe {
            let mut sa: libc::sigaction = core::mem::zeroed();
            sa.sa_sigaction = on_signal as *const () as usize;
            libc::sigemptyset(&mut sa.sa_mask);
            sa.sa_flags = 0;
            libc::sigaction(signal, &sa, core::ptr::null_mut());
        }
    }
}

/// `true` once SIGTERM or SIGINT arrived.
pub fn stop_requested() -> bool {
    STOP.load(Ordering::SeqCst)
}

/// `true` once, after a chaos run asked this process to corrupt its stage's state
/// ([`rtflight_msg::FaultSignal::Corrupt`]): the request is taken.
pub fn take_corrupt_request() -> bool {
    CORRUPT.swap(false, Ordering::SeqCst)
}

/// The signal that requested the stop (0 if none).
pub fn stop_signal() -> i32 {
    SIGNAL.load(Ordering::SeqCst)
}

/// The supervisor's pid if a launcher started this process.
pub fn supervisor_pid() -> Option<u32> {
    std::env::var(SUPERVISOR_PID_ENV).ok()?.parse().ok()
}

/// `true` once the supervisor that started this process has died (its parent-death signal
/// arrived, or its parent is not the supervisor any more). Always `false` for a process
/// started by hand.
pub fn orphaned() -> bool {
    ORPHANED.load(Ordering::Relaxed)
}

/// For a supervised process, once at start-up: arms the parent-death signal, switches core
/// files off (an injected SIGSEGV must leave nothing behind), and checks that the supervisor
/// is still the parent (it may have died before the signal was armed).
pub fn check_parent() {
    if let Some(pid) = supervisor_pid() {
        if let Some(signal) = std::env::var(PARENT_DEATH_SIGNAL_ENV)
            .ok()
            .and_then(|s| s.parse::<libc::c_int>().ok())
        {
            // SAFETY: plain prctl with a signal number.
            unsafe { libc::prctl(libc::PR_SET_PDEATHSIG, signal as libc::c_ulong) };
        }
        let none = libc::rlimit {
            rlim_cur: 0,
            rlim_max: 0,
        };
        // SAFETY: valid pointer to a valid rlimit.
        unsafe { libc::setrlimit(libc::RLIMIT_CORE, &none) };
        // SAFETY: getppid has no preconditions.
        let parent = unsafe { libc::getppid() } as u32;
        if parent != pid {
            ORPHANED.store(true, Ordering::SeqCst);
        }
    }
}

/// `false` once the supervisor that started this process is gone (its parent changed);
/// `true` for a process started by hand.
pub fn supervisor_alive() -> bool {
    match supervisor_pid() {
        // SAFETY: getppid has no preconditions.
        Some(pid) => (unsafe { libc::getppid() }) as u32 == pid,
        None => true,
    }
}

/// Waits `linger` for a supervisor to take a stopping process's final samples — unless there
/// is no supervisor left to take them.
pub fn linger_for_supervisor(linger: std::time::Duration) {
    if supervisor_alive() && !orphaned() {
        std::thread::sleep(linger);
    }
}
