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
    lock_own_memory(name, report.mlocked);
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

/// Locks memory if asked; `true` if done. `mlockall(MCL_CURRENT | MCL_FUTURE | MCL_ONFAULT)`:
/// every page the process has or will map is locked the moment it is touched, and never paged
/// out after. What a process owns is then locked whole at the end of its start-up
/// ([`lock_own_memory`]); what it only uses — the system's shared libraries (libc and libm
/// alone are 2.7 MB, of which a loop touches a fraction) and the shared-memory segments of
/// the services it reads and writes — stays locked as touched, so it costs RAM for what the
/// process uses, not for all it maps. Without `MCL_ONFAULT` (Linux < 4.4), everything whole.
pub fn lock_memory(name: &str, mlockall: bool) -> bool {
    if !mlockall {
        return false;
    }
    // SAFETY: plain syscall with constant flags.
    let mut rc =
        unsafe { libc::mlockall(libc::MCL_CURRENT | libc::MCL_FUTURE | libc::MCL_ONFAULT) };
    if rc != 0 && std::io::Error::last_os_error().raw_os_error() == Some(libc::EINVAL) {
        // SAFETY: as above.
        rc = unsafe { libc::mlockall(libc::MCL_CURRENT | libc::MCL_FUTURE) };
    }
    if rc != 0 {
        eprintln!(
            "{name}: warning: mlockall failed ({}); memory may be paged",
            std::io::Error::last_os_error()
        );
    }
    rc == 0
}

/// One line of `/proc/self/maps`.
#[derive(Debug, Clone, PartialEq, Eq)]
struct Mapping {
    start: usize,
    end: usize,
    /// Readable (not a `PROT_NONE` guard page or reserve, which `mlock` refuses).
    readable: bool,
    /// The inode of the file mapped (0: anonymous).
    inode: u64,
    /// The path, `[heap]`, `[stack]`, … or empty.
    path: String,
}

fn parse_maps(text: &str) -> Vec<Mapping> {
    text.lines()
        .filter_map(|line| {
            let mut fields = line.split_whitespace();
            let (start, end) = fields.next()?.split_once('-')?;
            let perms = fields.next()?;
            let _offset = fields.next()?;
            let _device = fields.next()?;
            let inode = fields.next()?.parse().ok()?;
            Some(Mapping {
                start: usize::from_str_radix(start, 16).ok()?,
                end: usize::from_str_radix(end, 16).ok()?,
                readable: perms.starts_with('r'),
                inode,
                path: fields.collect::<Vec<_>>().join(" "),
            })
        })
        .collect()
}

/// The mappings a process owns, to lock whole: its executable's (`exe_inode`), its
/// anonymous memory (large allocations: the histograms' counters) and its stack — so a
/// loop never takes a page fault on its own code or a preallocated buffer. Not the heap's
/// free space (a start-up's temporaries, trimmed), the shared libraries, the vDSO or the
/// shared-memory segments.
fn own_mappings(maps: &[Mapping], exe_inode: u64) -> impl Iterator<Item = &Mapping> {
    maps.iter().filter(move |m| {
        let executable = m.inode != 0 && m.inode == exe_inode;
        let anonymous = m.inode == 0 && (m.path.is_empty() || m.path == "[stack]");
        m.readable && (executable || anonymous)
    })
}

/// At the end of a start-up (its ports open, its buffers allocated): returns the heap's
/// free pages to the system and locks what the process owns whole ([`own_mappings`]).
/// Without `mlockall` (or if it failed), nothing.
pub fn lock_own_memory(name: &str, mlocked: bool) {
    if !mlocked {
        return;
    }
    // SAFETY: glibc's malloc_trim takes no pointer; it releases free heap pages.
    unsafe { libc::malloc_trim(0) };
    use std::os::unix::fs::MetadataExt;
    let (Ok(maps), Ok(exe)) = (
        std::fs::read_to_string("/proc/self/maps"),
        std::fs::metadata("/proc/self/exe"),
    ) else {
        eprintln!("{name}: warning: cannot read /proc/self/maps; memory locked as touched only");
        return;
    };
    for m in own_mappings(&parse_maps(&maps), exe.ino()) {
        // SAFETY: the range is one of this process's mappings, as the kernel listed it.
        let rc = unsafe { libc::mlock(m.start as *const libc::c_void, m.end - m.start) };
        if rc != 0 {
            eprintln!(
                "{name}: warning: mlock of {:#x}-{:#x} {} failed ({})",
                m.start,
                m.end,
                m.path,
                std::io::Error::last_os_error()
            );
        }
    }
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

#[cfg(test)]
mod tests {
    #![allow(
        clippy::unwrap_used,
        reason = "a test fails by panicking: an unwrap, expect or panic is its assertion, with the reason in the message"
    )]
    use super::*;

    const MAPS: &str = "\
55d0c0000000-55d0c0100000 r--p 00000000 fd:01 4242 /work/target/release/rtflight-mixer
55d0c0100000-55d0c0500000 r-xp 00100000 fd:01 4242 /work/target/release/rtflight-mixer (deleted)
55d0c1000000-55d0c1100000 rw-p 00000000 00:00 0 [heap]
7f0000000000-7f0000080000 rw-p 00000000 00:00 0 
7f0000080000-7f0004000000 ---p 00000000 00:00 0 
7f0000100000-7f0000300000 r-xp 00028000 fd:01 777 /usr/lib/x86_64-linux-gnu/libc.so.6
7f0000400000-7f0000500000 rw-s 00000000 00:19 99 /dev/shm/iox2_rtf_x500_abc.data
7ffc00000000-7ffc00021000 rw-p 00000000 00:00 0 [stack]
7ffc00100000-7ffc00102000 r-xp 00000000 00:00 0 [vdso]
";

    #[test]
    fn maps_lines_parse_with_and_without_a_path() {
        let maps = parse_maps(MAPS);
        assert_eq!(maps.len(), 9);
        assert!(maps[3].readable && !maps[4].readable);
        assert_eq!(maps[0].start, 0x55d0c0000000);
        assert_eq!(maps[0].end, 0x55d0c0100000);
        assert_eq!(maps[0].inode, 4242);
        assert_eq!(
            maps[1].path,
            "/work/target/release/rtflight-mixer (deleted)"
        );
        assert_eq!(maps[3].path, "");
        assert!(parse_maps("garbage\n\n1-2 r--p").is_empty());
    }

    #[test]
    fn a_process_locks_whole_its_executable_its_anonymous_memory_and_its_stack_only() {
        let maps = parse_maps(MAPS);
        let own: Vec<&str> = own_mappings(&maps, 4242).map(|m| m.path.as_str()).collect();
        // The executable (even replaced on disk: matched by inode), an anonymous mapping,
        // the stack; not the heap, a malloc arena's unreadable reserve, libc, the shared
        // memory or the vDSO.
        assert_eq!(
            own,
            [
                "/work/target/release/rtflight-mixer",
                "/work/target/release/rtflight-mixer (deleted)",
                "",
                "[stack]"
            ]
        );
    }
}
