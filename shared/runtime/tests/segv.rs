//! A SIGSEGV sent by another process kills a process of the stack at the first try, as a
//! memory fault would: with the Rust runtime's own handler alone (its stack-overflow guard),
//! the first one is caught and the process runs on (issue: `rtflight chaos --signal segv`
//! injected one fault of eight and that one killed nothing).
//!
//! The test runs itself again as the target: with [`CHILD_ENV`] set it installs the stack's
//! handlers, says so, and waits to be killed.

#![allow(
    clippy::expect_used,
    clippy::unwrap_used,
    clippy::panic,
    reason = "test: a failed expect is a failed test, with the reason in the message"
)]

use std::io::{BufRead, BufReader};
use std::os::unix::process::ExitStatusExt;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

const CHILD_ENV: &str = "RTFLIGHT_SEGV_TEST_CHILD";
const TEST: &str = "a_sigsegv_sent_by_another_process_kills_at_the_first_try";
const READY: &str = "segv-target-ready";

#[test]
fn a_sigsegv_sent_by_another_process_kills_at_the_first_try() {
    if std::env::var_os(CHILD_ENV).is_some() {
        rtflight_runtime::signals::install();
        // The test harness may print its own "test … ..." before this on the same line.
        println!("{READY}");
        loop {
            std::thread::sleep(Duration::from_millis(50));
        }
    }
    let mut child = Command::new(std::env::current_exe().unwrap())
        .args(["--exact", TEST, "--nocapture", "--test-threads=1"])
        .env(CHILD_ENV, "1")
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .expect("spawn the target");
    let stdout = child.stdout.take().unwrap();
    let (tx, rx) = std::sync::mpsc::channel();
    std::thread::spawn(move || {
        let ready = BufReader::new(stdout)
            .lines()
            .any(|l| l.is_ok_and(|l| l.contains(READY)));
        let _ = tx.send(ready);
    });
    if rx.recv_timeout(Duration::from_secs(30)) != Ok(true) {
        let _ = child.kill();
        let _ = child.wait();
        panic!("the target never said it was ready");
    }
    let pid = child.id() as libc::pid_t;
    // SAFETY: kill(2) on this test's own child.
    unsafe { libc::kill(pid, libc::SIGSEGV) };
    let deadline = Instant::now() + Duration::from_secs(10);
    let status = loop {
        if let Some(status) = child.try_wait().unwrap() {
            break status;
        }
        if Instant::now() > deadline {
            let _ = child.kill();
            let _ = child.wait();
            panic!("the first SIGSEGV left the target running");
        }
        std::thread::sleep(Duration::from_millis(10));
    };
    assert_eq!(status.signal(), Some(libc::SIGSEGV), "{status:?}");
}
