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
    let mut report = RtReport::default();
    if let Some(core) = placement.core {
        let cores = core_affinity::get_core_ids().unwrap_or_default();
        match cores.into_iter().find(|c| c.id == core) {
            Some(id) if core_affinity::set_for_current(id) => report.pinned = true,
            Some(_) => eprintln!(
                "{name}: warning: the OS refused to pin this process to core {core}; running unpinned"
            ),
            None => eprintln!(
                "{name}: warning: core {core} does not exist on this machine; running unpinned"
            ),
        }
    }
    if placement.priority > 0 {
        use thread_priority::{
            RealtimeThreadSchedulePolicy, ThreadPriority, ThreadPriorityValue,
            ThreadSchedulePolicy, set_thread_priority_and_policy, thread_native_id,
        };
        let result = ThreadPriorityValue::try_from(placement.priority)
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
            Ok(()) => report.fifo = true,
            Err(e) => eprintln!(
                "{name}: warning: the OS refused SCHED_FIFO priority {} ({e}); running SCHED_OTHER",
                placement.priority
            ),
        }
    }
    if mlockall {
        // SAFETY: plain syscall with constant flags.
        let rc = unsafe { libc::mlockall(libc::MCL_CURRENT | libc::MCL_FUTURE) };
        if rc == 0 {
            report.mlocked = true;
        } else {
            eprintln!(
                "{name}: warning: mlockall failed ({}); memory may be paged",
                std::io::Error::last_os_error()
            );
        }
    }
    report
}
