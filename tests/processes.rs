//! The processes on their own, as an operator runs them by hand or under systemd: each starts
//! alone, blocks without burning CPU while it has nothing to do, and stops cleanly on SIGTERM.

#![allow(
    clippy::panic,
    clippy::unwrap_used,
    clippy::expect_used,
    reason = "test helpers in this file fail the test by panicking, with the reason"
)]

mod common;

use common::*;
use std::time::Duration;

fn cpu_ticks(pid: u32) -> u64 {
    let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).unwrap();
    // Fields after the command name: utime is field 14, stime field 15 (1-based).
    let after = &stat[stat.rfind(')').unwrap() + 2..];
    let fields: Vec<&str> = after.split(' ').collect();
    fields[11].parse::<u64>().unwrap() + fields[12].parse::<u64>().unwrap()
}

/// Starts `rtflight-<role> --config <config>` with no launcher, its stderr to `stderr`.
fn start_alone(
    dir: &std::path::Path,
    role: &str,
    config: &std::path::Path,
    stderr: std::process::Stdio,
) -> std::process::Child {
    std::process::Command::new(dir.join(format!("rtflight-{role}")))
        .arg("--config")
        .arg(config)
        .stdout(std::process::Stdio::null())
        .stderr(stderr)
        .spawn()
        .unwrap()
}

/// Kills whatever is left of the children if the test fails half-way.
struct Children(Vec<(String, std::process::Child)>, String);

impl Drop for Children {
    fn drop(&mut self) {
        for (_, c) in &mut self.0 {
            let _ = c.kill();
            let _ = c.wait();
        }
        if let Ok(node) = rtflight_msg::create_node(&self.1, "rtflight-test-cleanup") {
            node.try_cleanup_dead_nodes();
        }
        remove_management_file(&self.1);
    }
}

#[test]
fn idle_processes_block_instead_of_spinning_and_stop_cleanly_on_sigterm() {
    require_stack_binaries();
    let (vehicle, config) = unique_config("idle", &[]);
    let dir = std::path::Path::new(env!("CARGO_BIN_EXE_rtflight"))
        .parent()
        .unwrap()
        .to_path_buf();
    let mut guard = Children(Vec::new(), vehicle.clone());
    let children = &mut guard.0;
    for role in [
        "plant",
        "estimator",
        "commander",
        "position",
        "attitude",
        "mixer",
        "actuator",
    ] {
        let child = start_alone(&dir, role, &config, std::process::Stdio::inherit());
        children.push((role.to_owned(), child));
    }
    // Without a launcher nobody says "go": every process has set up and is waiting.
    std::thread::sleep(Duration::from_millis(1500));
    let before: Vec<u64> = children.iter().map(|(_, c)| cpu_ticks(c.id())).collect();
    std::thread::sleep(Duration::from_secs(2));
    let after: Vec<u64> = children.iter().map(|(_, c)| cpu_ticks(c.id())).collect();
    // SAFETY: sysconf is always safe to call.
    let hz = unsafe { libc::sysconf(libc::_SC_CLK_TCK) } as f64;
    for ((role, _), (b, a)) in children.iter().zip(before.iter().zip(&after)) {
        let share = (a - b) as f64 / hz / 2.0;
        println!("idle {role}: {:.2} % of a core", 100.0 * share);
        // A busy-polling loop would use ~100 %; a blocked one wakes only for its stop checks.
        assert!(
            share < 0.05,
            "rtflight-{role} used {:.1} % of a core while idle",
            100.0 * share
        );
    }
    for (_, c) in children.iter() {
        // SAFETY: kill(2) on our own children.
        unsafe { libc::kill(c.id() as i32, libc::SIGTERM) };
    }
    for (role, mut c) in children.drain(..) {
        let status = c.wait().unwrap();
        assert_eq!(
            status.code(),
            Some(0),
            "rtflight-{role} did not stop cleanly on SIGTERM: {status:?}"
        );
    }
    assert!(
        leftover_shm(&vehicle).is_empty(),
        "{:?}",
        leftover_shm(&vehicle)
    );
    remove_management_file(&vehicle);
    std::fs::remove_dir_all(config.parent().unwrap()).ok();
}

/// Per kind of mapping of `/proc/<pid>/smaps`.
#[derive(Default, Debug)]
struct Kind {
    size_kib: u64,
    rss_kib: u64,
    /// Mappings locked (`lo`), and of those locked as touched (`lf`, `MCL_ONFAULT`).
    locked: usize,
    on_fault: usize,
    mappings: usize,
}

#[derive(Default, Debug)]
struct Mapped {
    executable: Kind,
    libc: Kind,
    shared_memory: Kind,
}

fn mapped(pid: u32, executable: &std::path::Path) -> Mapped {
    let smaps = std::fs::read_to_string(format!("/proc/{pid}/smaps")).unwrap();
    let exe = executable.to_str().unwrap();
    let mut m = Mapped::default();
    let mut current: Option<&mut Kind> = None;
    for line in smaps.lines() {
        let mut fields = line.split_whitespace();
        let first = fields.next().unwrap_or("");
        if first.contains('-') && !first.ends_with(':') {
            let path = line.split_whitespace().nth(5).unwrap_or("");
            current = if path == exe {
                Some(&mut m.executable)
            } else if path.contains("/libc.so") {
                Some(&mut m.libc)
            } else if path.starts_with("/dev/shm/") {
                Some(&mut m.shared_memory)
            } else {
                None
            };
            if let Some(c) = current.as_deref_mut() {
                c.mappings += 1;
            }
            continue;
        }
        let Some(c) = current.as_deref_mut() else {
            continue;
        };
        match first {
            "Size:" => c.size_kib += fields.next().unwrap().parse::<u64>().unwrap(),
            "Rss:" => c.rss_kib += fields.next().unwrap().parse::<u64>().unwrap(),
            "VmFlags:" => {
                let flags: Vec<&str> = fields.collect();
                c.locked += usize::from(flags.contains(&"lo"));
                c.on_fault += usize::from(flags.contains(&"lf"));
            }
            _ => {}
        }
    }
    m
}

#[test]
fn a_control_process_locks_its_own_code_whole_and_what_it_shares_only_as_far_as_it_uses_it() {
    require_stack_binaries();
    let (vehicle, config) = unique_config("mlock", &[]);
    let dir = std::path::Path::new(env!("CARGO_BIN_EXE_rtflight"))
        .parent()
        .unwrap()
        .to_path_buf();
    let mut guard = Children(Vec::new(), vehicle.clone());
    for role in ["estimator", "mixer"] {
        let stderr = std::fs::File::create(config.with_file_name(format!("{role}.err"))).unwrap();
        let child = start_alone(&dir, role, &config, stderr.into());
        guard.0.push((role.to_owned(), child));
    }
    // Set up and waiting for the launcher's "go": the end of start-up has passed.
    std::thread::sleep(Duration::from_millis(1500));
    for (role, child) in &guard.0 {
        let m = mapped(child.id(), &dir.join(format!("rtflight-{role}")));
        println!("{role}: {m:?}");
        // Its own code, whole: no page fault on a path a flight takes for the first time.
        let exe = &m.executable;
        assert!(exe.size_kib > 1024 && exe.mappings >= 2, "{role}: {m:?}");
        assert_eq!(
            exe.rss_kib, exe.size_kib,
            "{role}: executable not resident whole: {m:?}"
        );
        assert_eq!(exe.locked, exe.mappings, "{role}: {m:?}");
        assert_eq!(
            exe.on_fault, 0,
            "{role}: executable locked only as touched: {m:?}"
        );
        // The system's libc and the stack's shared memory: locked as far as touched — not
        // all of what is mapped (mlockall without MCL_ONFAULT would make both whole).
        for (what, k) in [("libc", &m.libc), ("shared memory", &m.shared_memory)] {
            assert!(k.mappings > 0, "{role}: no {what}: {m:?}");
            assert_eq!(k.on_fault, k.mappings, "{role}: {what} {m:?}");
            assert!(
                k.rss_kib < k.size_kib,
                "{role}: {what} resident whole: {m:?}"
            );
        }
    }
    for (_, c) in &mut guard.0 {
        // SAFETY: kill(2) on our own children.
        unsafe { libc::kill(c.id() as i32, libc::SIGTERM) };
        c.wait().unwrap();
    }
    guard.0.clear();
    for role in ["estimator", "mixer"] {
        let said = std::fs::read_to_string(config.with_file_name(format!("{role}.err"))).unwrap();
        // Every mapping it owns was locked (an unreadable guard page is not tried).
        assert!(!said.contains("warning"), "rtflight-{role}: {said}");
    }
    std::fs::remove_dir_all(config.parent().unwrap()).ok();
}
