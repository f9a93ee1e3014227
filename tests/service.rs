//! The stack as a systemd service: the unit `rtflight service` writes (checked by Debian's
//! `systemd-analyze verify`), and the launcher's side of the notify protocol, against a
//! socket this test listens on as systemd would.

#![allow(
    clippy::panic,
    clippy::unwrap_used,
    clippy::expect_used,
    reason = "test helpers in this file fail the test by panicking, with the reason"
)]

mod common;

use common::*;
use std::time::{Duration, Instant};

fn rtflight(args: &[&str]) -> std::process::Output {
    std::process::Command::new(env!("CARGO_BIN_EXE_rtflight"))
        .args(args)
        .output()
        .unwrap()
}

#[test]
fn the_printed_unit_passes_systemd_analyze_verify_and_install_writes_the_same() {
    let (vehicle, config) = unique_config("unit", &[]);
    let out = rtflight(&["service", "print", "--config", config.to_str().unwrap()]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let unit = String::from_utf8(out.stdout).unwrap();
    let abs = std::fs::canonicalize(&config).unwrap();
    assert!(
        unit.contains(&format!(
            "fly --realtime --operator gcs --repeat-mission --config {}",
            abs.display()
        )),
        "{unit}"
    );
    let dir = config.parent().unwrap();
    let out = rtflight(&[
        "service",
        "install",
        "--config",
        config.to_str().unwrap(),
        "--dir",
        dir.to_str().unwrap(),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let path = dir.join(format!("rtflight-{vehicle}.service"));
    assert_eq!(std::fs::read_to_string(&path).unwrap(), unit);
    assert!(String::from_utf8_lossy(&out.stdout).contains("systemctl enable --now"));
    let verify = std::process::Command::new("systemd-analyze")
        .arg("verify")
        .arg(&path)
        .output()
        .expect("systemd-analyze (Debian's systemd package) must be installed: scripts/test-all.sh installs it");
    assert!(
        verify.status.success(),
        "{}{}",
        String::from_utf8_lossy(&verify.stdout),
        String::from_utf8_lossy(&verify.stderr)
    );
    // The check is real: a broken unit is refused.
    let broken = dir.join("rtflight-broken.service");
    std::fs::write(&broken, unit.replace("Type=notify", "Type=notifyy")).unwrap();
    let verify = std::process::Command::new("systemd-analyze")
        .arg("verify")
        .arg(&broken)
        .output()
        .unwrap();
    assert!(!verify.status.success() || !verify.stderr.is_empty());
    std::fs::remove_dir_all(dir).ok();
}

#[test]
fn a_unit_for_a_missing_configuration_or_user_is_refused_with_the_reason() {
    let out = rtflight(&["service", "print", "--config", "/nonexistent/x.toml"]);
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("configuration /nonexistent/x.toml"), "{err}");
    let out = rtflight(&["service", "print", "--user", "rtflight-no-such-user"]);
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("no user \"rtflight-no-such-user\""), "{err}");
    assert!(out.stdout.is_empty());
}

#[test]
fn the_launcher_tells_systemd_ready_watchdog_status_and_stopping() {
    let _one = heavy();
    let (vehicle, config) = unique_config("notify", &[]);
    let socket = config.with_file_name("notify.sock");
    let server = std::os::unix::net::UnixDatagram::bind(&socket).unwrap();
    server
        .set_read_timeout(Some(Duration::from_millis(500)))
        .unwrap();
    let mut stack = Stack::run_with_env(
        "fly",
        &vehicle,
        &config,
        &["--realtime", "--operator", "gcs", "--no-log"],
        &[
            ("NOTIFY_SOCKET", socket.to_str().unwrap()),
            ("WATCHDOG_USEC", "400000"),
        ],
    );
    let mut messages: Vec<String> = Vec::new();
    let receive_until = |messages: &mut Vec<String>, done: &dyn Fn(&[String]) -> bool| {
        let deadline = Instant::now() + Duration::from_secs(60);
        let mut buf = [0u8; 1024];
        while !done(messages) && Instant::now() < deadline {
            if let Ok(n) = server.recv(&mut buf) {
                messages.push(String::from_utf8_lossy(&buf[..n]).into_owned());
            }
        }
        assert!(done(messages), "{messages:#?}");
    };
    // READY once every process is up, then the watchdog every half interval.
    receive_until(&mut messages, &|m| {
        m.iter().any(|s| s.starts_with("READY=1\nSTATUS="))
            && m.iter().filter(|s| *s == "WATCHDOG=1").count() >= 3
    });
    let ready = messages
        .iter()
        .position(|s| s.starts_with("READY=1"))
        .unwrap();
    assert!(
        messages[..ready].iter().all(|s| s != "WATCHDOG=1"),
        "{messages:#?}"
    );
    // No child process was handed the socket: only the launcher speaks for the service.
    let children = stack.children();
    assert!(children.len() >= 7, "{children:?}");
    for (pid, cmd) in children {
        let environ = std::fs::read(format!("/proc/{pid}/environ")).unwrap_or_default();
        assert!(
            !String::from_utf8_lossy(&environ).contains("NOTIFY_SOCKET"),
            "{cmd}"
        );
    }
    // SAFETY: kill(2) on the launcher we started.
    unsafe { libc::kill(stack.pid(), libc::SIGTERM) };
    receive_until(&mut messages, &|m| {
        m.iter()
            .any(|s| s.starts_with("STOPPING=1\nSTATUS=stopping: signal"))
    });
    let out = stack.wait(Duration::from_secs(60));
    assert!(out.code.is_some(), "{}", out.stderr);
    assert_nothing_left(&stack);
    std::fs::remove_dir_all(config.parent().unwrap()).ok();
}
