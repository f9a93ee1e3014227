//! A wake-up never sleeps through a published sample, does not wake twice for one
//! notification, and runs out its timeout (the alarm thread's signal), short or long.
#![allow(
    clippy::expect_used,
    reason = "test helpers: a failed expect is a failed test, with the reason in the message"
)]

use iceoryx2::prelude::*;
use rtflight_laws::schedule::Role;
use std::time::{Duration, Instant};

/// A wake-up and a notifier on the plant's wake-up service of a vehicle of this test.
struct Fixture {
    _node: Node<rtflight_msg::Ipc>,
    wake: rtflight_msg::Wake,
    notifier: iceoryx2::port::notifier::Notifier<rtflight_msg::Ipc>,
    publisher: rtflight_msg::Pub<rtflight_msg::Progress>,
    subscriber: rtflight_msg::Sub<rtflight_msg::Progress>,
    // Last: dropped after the node.
    _files: Files,
}

/// Removes the vehicle's iceoryx2 files from /dev/shm once everything else is gone.
struct Files(String);

impl Drop for Files {
    fn drop(&mut self) {
        rtflight_msg::remove_shm_files(&self.0, rtflight_msg::ShmFiles::All);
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
fn a_wait_runs_out_its_timeout_short_or_long() {
    let f = Fixture::new("timeout");
    for ms in [30, 5, 60, 2] {
        let timeout = Duration::from_millis(ms);
        let (woke, took) = f.wait(timeout);
        assert!(
            !woke && took >= timeout && took < timeout + Duration::from_millis(500),
            "{ms} ms: {woke} {took:?}"
        );
    }
}

#[test]
fn a_notification_sent_before_the_wait_wakes_it_at_once() {
    let f = Fixture::new("early");
    f.notifier.notify().expect("notify");
    // The wait takes the notification first, finds no sample, and blocks: a notification
    // without a sample is not looked for before blocking, but its state says NOTIFIED...
    let (woke, took) = f.wait(Duration::from_millis(20));
    assert!(
        !woke && took >= Duration::from_millis(20),
        "{woke} {took:?}"
    );
    // ...and a sample published with it is found without blocking.
    f.publish();
    f.notifier.notify().expect("notify");
    let (woke, took) = f.wait(Duration::from_secs(5));
    assert!(woke && took < Duration::from_secs(1), "{woke} {took:?}");
    assert_eq!(f.take(), 1);
}

#[test]
fn one_notification_wakes_one_wait() {
    let f = Fixture::new("once");
    // Blocked first, so the notification's datagram is what wakes it.
    let (woke, took) = f.wait_for_another_thread("once", Duration::from_millis(30));
    assert!(woke && took < Duration::from_secs(4), "{woke} {took:?}");
    // Its count is taken: the next wait blocks, rather than waking at once for the same
    // notification (a futile pass of the loop).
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

/// Sets the calling thread's policy and priority.
fn set_scheduling(policy: libc::c_int, priority: libc::c_int) -> libc::c_int {
    let param = libc::sched_param {
        sched_priority: priority,
    };
    // SAFETY: sets the calling thread's own scheduling.
    unsafe { libc::pthread_setschedparam(libc::pthread_self(), policy, &param) }
}

/// Pins the calling thread to `core`.
fn pin(core: usize) {
    // SAFETY: a cpu set on the stack, applied to the calling thread.
    unsafe {
        let mut set: libc::cpu_set_t = core::mem::zeroed();
        libc::CPU_SET(core, &mut set);
        assert_eq!(
            libc::sched_setaffinity(0, core::mem::size_of::<libc::cpu_set_t>(), &set),
            0,
            "sched_setaffinity: {}",
            std::io::Error::last_os_error()
        );
    }
}

/// The cores the calling thread may run on.
fn cores() -> Vec<usize> {
    // SAFETY: a cpu set on the stack, filled for the calling thread.
    unsafe {
        let mut set: libc::cpu_set_t = core::mem::zeroed();
        assert_eq!(
            libc::sched_getaffinity(0, core::mem::size_of::<libc::cpu_set_t>(), &mut set),
            0
        );
        (0..libc::CPU_SETSIZE as usize)
            .filter(|&c| libc::CPU_ISSET(c, &set))
            .collect()
    }
}

#[test]
fn a_real_time_loops_alarm_runs_at_the_lowest_real_time_priority_on_every_core_and_ends_a_wait() {
    let all = cores();
    let f = Fixture::new("sched");
    // The loop takes its placement after its wake-up exists, as a process does at the end of
    // its start-up: the alarm thread was spawned at SCHED_OTHER.
    pin(all[all.len() - 1]);
    assert_eq!(
        set_scheduling(libc::SCHED_FIFO, 10),
        0,
        "SCHED_FIFO needs root or CAP_SYS_NICE"
    );
    let before = f.wake.alarm_scheduling().expect("alarm scheduling");
    assert_eq!(before.policy, libc::SCHED_OTHER, "{before:?}");
    f.wake.follow_caller_scheduling().expect("follow");
    let after = f.wake.alarm_scheduling().expect("alarm scheduling");
    // Back to SCHED_OTHER before any assertion can fail, for the rest of the test binary.
    let (woke, took) = f.wait(Duration::from_millis(20));
    set_scheduling(libc::SCHED_OTHER, 0);
    // Real time, below every loop; not held to the loop's core (a core busy with
    // higher-priority work would hold back the alarm too).
    assert_eq!(
        after,
        rtflight_msg::AlarmScheduling {
            policy: libc::SCHED_FIFO,
            priority: rtflight_msg::ALARM_PRIORITY,
            cores: all,
        }
    );
    assert!(
        !woke && took >= Duration::from_millis(20) && took < Duration::from_millis(520),
        "{woke} {took:?}"
    );
}

#[test]
fn a_loop_at_sched_other_leaves_its_alarm_at_sched_other() {
    let all = cores();
    let f = Fixture::new("other");
    pin(0);
    f.wake.follow_caller_scheduling().expect("follow");
    let after = f.wake.alarm_scheduling().expect("alarm scheduling");
    assert_eq!(
        after,
        rtflight_msg::AlarmScheduling {
            policy: libc::SCHED_OTHER,
            priority: 0,
            cores: all,
        }
    );
}
