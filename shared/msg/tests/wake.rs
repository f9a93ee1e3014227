//! A wake-up never sleeps through a published sample, even in the state iceoryx2 0.10's race
//! leaves behind (notification state NOTIFIED, the socket's datagram already read), and it
//! does not wake twice for one notification.
// Test helpers: a failed expect is a failed test, with the reason in the message.
#![allow(clippy::expect_used)]

use iceoryx2::prelude::*;
use rtflight_laws::schedule::Role;
use std::time::{Duration, Instant};

/// A wake-up and a notifier on the plant's wake-up service of a vehicle of this test.
struct Fixture {
    _node: Node<ipc::Service>,
    wake: rtflight_msg::Wake,
    notifier: iceoryx2::port::notifier::Notifier<ipc::Service>,
    publisher: rtflight_msg::Pub<rtflight_msg::Progress>,
    subscriber: rtflight_msg::Sub<rtflight_msg::Progress>,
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

fn vehicle(tag: &str) -> String {
    format!("twake{tag}{}", std::process::id())
}

impl Fixture {
    fn new(tag: &str) -> Self {
        let vehicle = vehicle(tag);
        let node = rtflight_msg::create_node(&vehicle, "wake-test").expect("node");
        let wake = rtflight_msg::wake(&node, &vehicle, Role::Plant).expect("wake");
        let notifier = rtflight_msg::wake_notifier(&node, &vehicle, Role::Plant).expect("notifier");
        let suffix = rtflight_msg::progress_suffix(Role::Plant);
        let publisher = rtflight_msg::publisher::<rtflight_msg::Progress>(&node, &vehicle, &suffix)
            .expect("publisher");
        let subscriber =
            rtflight_msg::subscriber::<rtflight_msg::Progress>(&node, &vehicle, &suffix)
                .expect("subscriber");
        Self {
            _node: node,
            wake,
            notifier,
            publisher,
            subscriber,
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
            let fd = self.wake.listener().file_descriptor().native_handle();
            libc::recv(fd, byte.as_mut_ptr().cast(), byte.len(), libc::MSG_DONTWAIT)
        };
        assert_eq!(n, 1, "the notification's datagram");
    }

    /// Waits (up to 5 s) while a thread with its own node notifies after `delay`; returns
    /// whether it woke, and how long it took. `tag` is the fixture's.
    fn wait_for_another_thread(&self, tag: &str, delay: Duration) -> (bool, Duration) {
        let name = vehicle(tag);
        let notifier = std::thread::spawn(move || {
            let node = rtflight_msg::create_node(&name, "wake-test-notifier").expect("node");
            let n = rtflight_msg::wake_notifier(&node, &name, Role::Plant).expect("notifier");
            std::thread::sleep(delay);
            n.notify().expect("notify");
        });
        let woke = self.wait(Duration::from_secs(5));
        notifier.join().expect("notifier thread");
        woke
    }

    /// Publishes a sample, as a producer does before it notifies.
    fn publish(&self) {
        rtflight_msg::send(&self.publisher, rtflight_msg::Header::default(), &()).expect("send");
    }

    /// Takes every published sample; how many there were.
    fn take(&self) -> usize {
        let mut n = 0;
        while let Ok(Some(_)) = self.subscriber.receive() {
            n += 1;
        }
        n
    }

    /// Waits, looking for a published sample first; returns whether it woke, and how long
    /// it took.
    fn wait(&self, timeout: Duration) -> (bool, Duration) {
        let start = Instant::now();
        let woke = self
            .wake
            .wait(timeout, || self.subscriber.has_samples().unwrap_or(false));
        (woke, start.elapsed())
    }
}

#[test]
fn a_plain_waitset_sleeps_through_the_lost_wake_up_and_wake_does_not() {
    let f = Fixture::new("stuck");
    f.lose_a_datagram();
    // The next producer's wake-up: no datagram is sent, since the state says NOTIFIED.
    f.notifier.notify().expect("notify");
    {
        let waitset = WaitSetBuilder::new()
            .signal_handling_mode(SignalHandlingMode::Disabled)
            .create::<ipc::Service>()
            .expect("waitset");
        let _guard = waitset
            .attach_notification(f.wake.listener())
            .expect("attach");
        let mut fired = false;
        let _ = waitset.wait_and_process_once_with_timeout(
            |_| {
                fired = true;
                CallbackProgression::Continue
            },
            Duration::from_millis(50),
        );
        assert!(
            !fired,
            "iceoryx2 now wakes here: its lost wake-up is fixed, and Wake's guard can go"
        );
    }
    // The wait finds the sample the skipped notification was for, without blocking.
    f.publish();
    let (woke, took) = f.wait(Duration::from_secs(5));
    assert!(woke && took < Duration::from_secs(1), "{woke} {took:?}");
    assert_eq!(f.take(), 1);
    // And the listener is healthy again: the next notification wakes the epoll wait itself.
    // (That wait's drain put the state back to IDLE.)
    let (woke, took) = f.wait(Duration::from_millis(20));
    assert!(
        !woke && took >= Duration::from_millis(20),
        "{woke} {took:?}"
    );
    f.publish();
    f.notifier.notify().expect("notify");
    let (woke, took) = f.wait(Duration::from_secs(5));
    assert!(woke && took < Duration::from_secs(1), "{woke} {took:?}");
}

#[test]
fn one_notification_wakes_one_wait() {
    let f = Fixture::new("once");
    // Blocked first, so the notification's datagram is what wakes it.
    let (woke, took) = f.wait_for_another_thread("once", Duration::from_millis(30));
    assert!(woke && took < Duration::from_secs(4), "{woke} {took:?}");
    // Its datagram is still in the socket: the next wait takes it and blocks, rather than
    // waking at once for the same notification (a futile pass of the loop).
    let (woke, took) = f.wait(Duration::from_millis(20));
    assert!(
        !woke && took >= Duration::from_millis(20),
        "{woke} {took:?}"
    );
    // Nothing pending: a wait runs out its timeout.
    let (woke, took) = f.wait(Duration::from_millis(20));
    assert!(
        !woke && took >= Duration::from_millis(20),
        "{woke} {took:?}"
    );
}

#[test]
fn wake_wakes_on_a_notification_from_another_thread_and_not_before() {
    let f = Fixture::new("thread");
    let (woke, took) = f.wait_for_another_thread("thread", Duration::from_millis(50));
    assert!(woke, "{took:?}");
    assert!(
        took >= Duration::from_millis(40) && took < Duration::from_secs(4),
        "{took:?}"
    );
}
