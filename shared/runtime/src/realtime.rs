//! Real-time set-up from the configuration: pin to a core (core_affinity), SCHED_FIFO at the
//! configured priority (thread-priority), `mlockall`. When the OS refuses, the process says
//! so once, clearly, and runs on (architecture.md §5).

use rtflight_config::Placement;

/// What was achieved.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct RtReport {
    /// Pinned to the configured core.
    pub pinned: bool,
    /// Running SCHED_FIFO.
    pub fifo: bool,
    /// Memory locked.
    pub mlocked: bool,
}

impl RtReport {
    /// Bit set for the status message: bit 0 pinned, bit 1 FIFO, bit 2 mlocked.
    pub fn bits(&self) -> u8 {
        u8::from(self.pinned) | (u8::from(self.fifo) << 1) | (u8::from(self.mlocked) << 2)
    }
}

/// Applies `placement` (and `mlockall` if asked) to the calling thread/process; `name`
/// prefixes the warnings.
pub fn apply(name: &str, placement: &Placement, mlockall: bool) -> RtReport {
    let mut report = apply_placement(name, placement, mlockall);
    report.fifo = apply_priority(name, placement.priority);
    report
}

/// Pins to the configured core and locks memory.
pub fn apply_placement(name: &str, placement: &Placement, mlockall: bool) -> RtReport {
    RtReport {
        pinned: placement.core.is_some_and(|core| pin(name, core)),
        mlocked: lock_memory(name, mlockall),
        fifo: false,
    }
}

/// Pins the calling thread to `core`; `true` if done.
pub fn pin(name: &str, core: usize) -> bool {
    let cores = core_affinity::get_core_ids().unwrap_or_default();
    match cores.into_iter().find(|c| c.id == core) {
        Some(id) if core_affinity::set_for_current(id) => true,
        Some(_) => {
            eprintln!(
                "{name}: warning: the OS refused to pin this process to core {core}; running unpinned"
            );
            false
        }
        None => {
            eprintln!(
                "{name}: warning: core {core} does not exist on this machine; running unpinned"
            );
            false
        }
    }
}

/// `mlockall(MCL_CURRENT | MCL_FUTURE)` if asked; `true` if done.
pub fn lock_memory(name: &str, mlockall: bool) -> bool {
    let mut locked = false;
    if mlockall {
        // SAFETY: plain syscall with constant flags.
        let rc = unsafe { libc::mlockall(libc::MCL_CURRENT | libc::MCL_FUTURE) };
        if rc == 0 {
            locked = true;
        } else {
            eprintln!(
                "{name}: warning: mlockall failed ({}); memory may be paged",
                std::io::Error::last_os_error()
            );
        }
    }
    locked
}

/// SCHED_FIFO at `priority` (0: stay SCHED_OTHER); `true` if applied. A restarted process
/// takes its priority only once its ports are open, at the end of its start-up, so opening
/// them (milliseconds of CPU) does not preempt the live stages on its core.
pub fn apply_priority(name: &str, priority: u8) -> bool {
    let mut fifo = false;
    if priority > 0 {
        use thread_priority::{
            RealtimeThreadSchedulePolicy, ThreadPriority, ThreadPriorityValue,
            ThreadSchedulePolicy, set_thread_priority_and_policy, thread_native_id,
        };
        let result = ThreadPriorityValue::try_from(priority)
            .map_err(|e| format!("{e:?}"))
            .and_then(|v| {
                set_thread_priority_and_policy(
                    thread_native_id(),
                    ThreadPriority::Crossplatform(v),
                    ThreadSchedulePolicy::Realtime(RealtimeThreadSchedulePolicy::Fifo),
                )
                .map_err(|e| format!("{e:?}"))
            });
        match result {
            Ok(()) => fifo = true,
            Err(e) => eprintln!(
                "{name}: warning: the OS refused SCHED_FIFO priority {priority} ({e}); running SCHED_OTHER"
            ),
        }
    }
    fifo
}
