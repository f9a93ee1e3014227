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
        let child = std::process::Command::new(dir.join(format!("rtflight-{role}")))
            .arg("--config")
            .arg(&config)
            .stdout(std::process::Stdio::null())
            .spawn()
            .unwrap();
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
