//! A wake-up listener never sleeps through a notification, even in the state iceoryx2 0.10's
//! race leaves behind (notification state NOTIFIED, the socket's datagram already read).
// Test helpers: a failed expect is a failed test, with the reason in the message.
#![allow(clippy::expect_used)]

use iceoryx2::prelude::*;
use rtflight_laws::schedule::Role;
use std::time::{Duration, Instant};

/// A listener, its WaitSet and a notifier on a wake-up service of a vehicle of this test.
struct Wake {
    _node: Node<ipc::Service>,
    listener: iceoryx2::port::listener::Listener<ipc::Service>,
    notifier: iceoryx2::port::notifier::Notifier<ipc::Service>,
    waitset: WaitSet<ipc::Service>,
    // Last: dropped after the node.
    _files: Files,
}

/// Removes the vehicle's iceoryx2 files from /dev/shm once everything else is gone.
struct Files(String);

impl Drop for Files {
    fn drop(&mut self) {
        let prefix = rtflight_msg::shm_prefix(&self.0);
        for e in std::fs::read_dir("/dev/shm")
            .into_iter()
            .flatten()
            .flatten()
        {
            if e.file_name().to_string_lossy().starts_with(&prefix) {
                let _ = std::fs::remove_file(e.path());
            }
        }
    }
}

impl Wake {
    fn new(tag: &str) -> Self {
        let vehicle = format!("twake{tag}{}", std::process::id());
        let node = rtflight_msg::create_node(&vehicle, "wake-test").expect("node");
        let listener = rtflight_msg::wake_listener(&node, &vehicle, Role::Plant).expect("listener");
        let notifier = rtflight_msg::wake_notifier(&node, &vehicle, Role::Plant).expect("notifier");
        let waitset = WaitSetBuilder::new()
            .signal_handling_mode(SignalHandlingMode::Disabled)
            .create::<ipc::Service>()
            .expect("waitset");
        Self {
            _node: node,
            listener,
            notifier,
            waitset,
            _files: Files(vehicle),
        }
    }

    /// Puts the listener in the state the race leaves: a notification sent (state NOTIFIED),
    /// its datagram read behind iceoryx2's back.
    fn lose_a_datagram(&self) {
        self.notifier.notify().expect("notify");
        let mut byte = [0u8; 32];
        // SAFETY: the descriptor stays open (the listener lives on); a non-blocking read
        // into a local buffer.
        let n = unsafe {
            let fd = self.listener.file_descriptor().native_handle();
            libc::recv(fd, byte.as_mut_ptr().cast(), byte.len(), libc::MSG_DONTWAIT)
        };
        assert_eq!(n, 1, "the notification's datagram");
    }
}

#[test]
fn a_plain_waitset_wait_sleeps_through_it_and_wait_for_wake_does_not() {
    let w = Wake::new("stuck");
    let _guard = w.waitset.attach_notification(&w.listener).expect("attach");
    w.lose_a_datagram();
    // The next producer's wake-up: no datagram is sent, since the state says NOTIFIED.
    w.notifier.notify().expect("notify");
    let mut fired = false;
    let _ = w.waitset.wait_and_process_once_with_timeout(
        |_| {
            fired = true;
            CallbackProgression::Continue
        },
        Duration::from_millis(50),
    );
    assert!(
        !fired,
        "iceoryx2 now wakes here: its lost wake-up is fixed, and wait_for_wake's guard can go"
    );
    // The guard finds the pending notification without blocking.
    let start = Instant::now();
    assert!(rtflight_msg::wait_for_wake(
        &w.waitset,
        &w.listener,
        Duration::from_secs(5)
    ));
    assert!(
        start.elapsed() < Duration::from_secs(1),
        "{:?}",
        start.elapsed()
    );
    // And the listener is healthy again: a new notification wakes the WaitSet itself.
    w.notifier.notify().expect("notify");
    let start = Instant::now();
    assert!(rtflight_msg::wait_for_wake(
        &w.waitset,
        &w.listener,
        Duration::from_secs(5)
    ));
    assert!(
        start.elapsed() < Duration::from_secs(1),
        "{:?}",
        start.elapsed()
    );
    // Nothing pending: a wait runs out its timeout.
    assert!(!rtflight_msg::wait_for_wake(
        &w.waitset,
        &w.listener,
        Duration::from_millis(20)
    ));
}

#[test]
fn wait_for_wake_wakes_on_a_notification_from_another_thread() {
    let w = Wake::new("thread");
    let _guard = w.waitset.attach_notification(&w.listener).expect("attach");
    let vehicle = format!("twakethread{}", std::process::id());
    let notifier = std::thread::spawn(move || {
        let node = rtflight_msg::create_node(&vehicle, "wake-test-notifier").expect("node");
        let n = rtflight_msg::wake_notifier(&node, &vehicle, Role::Plant).expect("notifier");
        std::thread::sleep(Duration::from_millis(50));
        n.notify().expect("notify");
    });
    let start = Instant::now();
    let woke = rtflight_msg::wait_for_wake(&w.waitset, &w.listener, Duration::from_secs(5));
    notifier.join().expect("notifier thread");
    drop(_guard);
    assert!(woke);
    assert!(
        start.elapsed() < Duration::from_secs(4),
        "{:?}",
        start.elapsed()
    );
}
