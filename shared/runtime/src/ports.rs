//! The typed ports a process opens on its node: [`Input`]s that keep the latest sample of a
//! topic (latest-value semantics, strict decoding), [`Output`]s that stamp the common header,
//! hold a step's sample until the harness sends it in the step's publish order and know whom
//! their topic wakes, and [`Ports`], the node and the registries the harness works through.

use crate::clock::monotonic_ns;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::update_connections::UpdateConnections;
use iceoryx2::prelude::*;
use rtflight_laws::schedule::{Role, Topic};
use rtflight_laws::stages::Sample;
use rtflight_msg::{Header, IpcError, Pub, Sub, UnknownByte, Wire};
use std::cell::{Cell, RefCell};
use std::collections::BTreeMap;
use std::rc::Rc;

/// The latest sample of a subscription with the wall time it was taken from the queue.
#[derive(Debug, Clone, Copy)]
pub struct Received<V> {
    /// Header as published.
    pub header: Header,
    /// Decoded value.
    pub value: V,
    /// CLOCK_MONOTONIC when received [ns].
    pub received_wall_ns: u64,
}

/// A typed subscription holding the latest value (latest-value semantics).
///
/// A topic may have two publishers of one role, an active standby's replicas
/// (`[runtime.<role>] standby = "active"`): both run every step and publish it. The input
/// keeps the first sample of each step and the newest step, and drops the other replica's
/// copy of a step it has (and anything older): a consumer runs once per step whichever
/// replica was first, and goes on when one of them dies. With the divergence check on
/// (lockstep), each dropped copy is compared with the kept one.
pub struct Input<T: Wire> {
    sub: Sub<T>,
    latest: Cell<Option<Received<T::Value>>>,
    stale: Cell<bool>,
    received: Cell<u64>,
    stale_events: Cell<u64>,
    rejected: Cell<u64>,
    last_rejection: Cell<Option<UnknownByte>>,
    replicas: ReplicaBook,
}

/// Steps whose kept sample's digest is remembered for the divergence check: the other
/// replica's copy of a step arrives within a step or two of the first in lockstep.
const REMEMBERED_STEPS: usize = 4;

/// Publishers whose newest step is tracked (two replicas, and a third while one is being
/// replaced).
const TRACKED_PUBLISHERS: usize = 4;

/// What an input knows of its topic's replicated publishers.
#[derive(Default)]
struct ReplicaBook {
    /// Compare each replica's copy of a step with the kept one (lockstep stage inputs).
    check: Cell<bool>,
    /// The other replica's copies dropped (or older samples).
    duplicates: Cell<u64>,
    /// (step, publisher pid, payload digest) of the samples kept, newest last.
    kept: Cell<[(u64, u32, u64); REMEMBERED_STEPS]>,
    /// (publisher pid, newest step) per publisher seen, most recent last.
    newest: Cell<[(u32, u64); TRACKED_PUBLISHERS]>,
    /// The replicas disagree (since the step of the last transition).
    diverged: Cell<bool>,
    /// Steps on which the replicas' copies differed.
    divergent_steps: Cell<u64>,
    /// A transition not reported yet: (step, diverged).
    transition: Cell<Option<(u64, bool)>>,
    /// The last step whose copy was found missing.
    last_missing: Cell<Option<u64>>,
}

impl ReplicaBook {
    fn note_publisher(&self, pid: u32, step: u64) {
        let mut newest = self.newest.get();
        match newest.iter().position(|(p, _)| *p == pid) {
            Some(i) => newest[i].1 = newest[i].1.max(step),
            None => {
                newest.rotate_left(1);
                newest[TRACKED_PUBLISHERS - 1] = (pid, step);
            }
        }
        self.newest.set(newest);
    }

    fn remember(&self, step: u64, pid: u32, digest: u64) {
        let mut kept = self.kept.get();
        kept.rotate_left(1);
        kept[REMEMBERED_STEPS - 1] = (step, pid, digest);
        self.kept.set(kept);
    }

    /// A replica finished `step` without its copy: the replicas disagree (counted once per
    /// step).
    fn missing(&self, step: u64) {
        if self.last_missing.get() == Some(step) {
            return;
        }
        self.last_missing.set(Some(step));
        self.divergent_steps.set(self.divergent_steps.get() + 1);
        if !self.diverged.get() {
            self.diverged.set(true);
            self.transition.set(Some((step, true)));
        }
    }

    /// Compares the other replica's copy of `step` with the kept one, if it is remembered.
    fn compare(&self, step: u64, pid: u32, digest: u64) {
        let Some(&(_, _, kept)) = self
            .kept
            .get()
            .iter()
            .find(|(s, p, _)| *s == step && *p != pid && *p != 0)
        else {
            return;
        };
        let diverged = kept != digest;
        if diverged {
            self.divergent_steps.set(self.divergent_steps.get() + 1);
        }
        if diverged != self.diverged.get() {
            self.diverged.set(diverged);
            self.transition.set(Some((step, diverged)));
        }
    }
}

/// A digest of a sample's value, whatever its header (sequence, publisher, wall times): two
/// replicas that ran the same law on the same inputs have the same digest. It hashes the
/// payload's field-by-field `Debug` text with a zero header — every float printed
/// exactly (shortest round-trip form), never a padding byte, no allocation.
fn value_digest<T: Wire>(value: &T::Value) -> u64 {
    use std::fmt::Write;
    struct Fnv(u64);
    impl Write for Fnv {
        fn write_str(&mut self, s: &str) -> std::fmt::Result {
            self.0 = crate::restore::fnv1a(s.as_bytes(), self.0);
            Ok(())
        }
    }
    let mut hash = Fnv(0);
    let _ = write!(hash, "{:?}", T::encode(Header::default(), value));
    hash.0
}

/// What the harness needs of any input, whatever its type.
pub trait InputPort {
    /// Takes every pending sample; the header and receive time of the newest one, if any.
    /// A sample that does not decode is counted ([`rejected`](Self::rejected)) and dropped:
    /// the latest value stays the last good one.
    fn drain(&self) -> Option<(Header, u64)>;
    /// `true` if a sample is waiting to be drained (what a [`rtflight_msg::Wake`] wait looks
    /// for before it blocks). A subscription that cannot connect says `false`: its samples
    /// are not delivered either, and the wait's timeout bounds the sleep.
    fn has_unread(&self) -> bool;
    /// Step of the latest sample.
    fn latest_step(&self) -> Option<u64>;
    /// Header of the latest sample.
    fn latest_header(&self) -> Option<Header>;
    /// CLOCK_MONOTONIC when the latest sample was received [ns].
    fn latest_received_wall_ns(&self) -> Option<u64>;
    /// Marks the input stale (its samples are withheld) or fresh; returns `true` on a change
    /// to stale.
    fn set_stale(&self, stale: bool) -> bool;
    /// The topic, if scheduled.
    fn topic(&self) -> Option<Topic>;
    /// Short name for telemetry (the service suffix).
    fn name(&self) -> &'static str;
    /// Number of stale episodes.
    fn stale_events(&self) -> u64;
    /// `true` while the input is stale (its samples withheld).
    fn is_stale(&self) -> bool;
    /// Samples that did not decode, and why the last one did not.
    fn rejected(&self) -> (u64, Option<UnknownByte>);
    /// The newest step published by `pid`, if it published since it was tracked.
    fn newest_step_of(&self, pid: u32) -> Option<u64>;
    /// The other replica's copies of steps already kept (and older samples), dropped.
    fn duplicates(&self) -> u64;
    /// Turns the replica divergence check on (lockstep stage inputs).
    fn check_replicas(&self);
    /// A change of the replicas' agreement not reported yet: (step, diverged).
    fn take_divergence(&self) -> Option<(u64, bool)>;
    /// Steps on which the replicas' copies differed.
    fn divergent_steps(&self) -> u64;
    /// Lockstep: one replica of the producer finished step `step` without publishing its
    /// sample while the other did: a divergence (the copy is missing).
    fn note_missing_copy(&self, step: u64);
}

impl<T: Wire> Input<T> {
    /// The latest sample if it is fresh: `None` before the first sample, and `None` while
    /// the input is stale (real-time mode: older than its deadline), so that the stage's
    /// documented failsafe takes over. What a law reads.
    pub fn fresh_sample(&self) -> Option<Sample<T::Value>> {
        if self.stale.get() {
            return None;
        }
        self.sample_any_age()
    }

    /// The latest sample whatever its age: for inputs whose last value stays in force when
    /// the producer goes quiet (the vehicle status: a silent commander must not disarm a
    /// flying vehicle; its restart rejoins from the topic's last value).
    pub fn sample_any_age(&self) -> Option<Sample<T::Value>> {
        self.latest
            .get()
            .map(|r| Sample::new(r.header.step, r.header.origin_timestamp_ns, r.value))
    }

    /// The latest sample as it was received, whatever its age: its header (step, sequence,
    /// publisher) and the wall time it was taken from the queue, for the runtime and tools.
    pub fn latest_received(&self) -> Option<Received<T::Value>> {
        self.latest.get()
    }

    /// Samples received so far.
    pub fn samples_received(&self) -> u64 {
        self.received.get()
    }

    /// Takes every pending sample like [`InputPort::drain`], handing each one that decodes
    /// to `each` (for a service with several publishers whose samples all matter: the
    /// supervisor reads both replicas' heartbeats and statuses).
    pub fn drain_each(&self, mut each: impl FnMut(&Received<T::Value>)) {
        while let Ok(Some(sample)) = self.sub.receive() {
            let payload: &T = &sample;
            let header = *payload.header();
            match payload.decode() {
                Ok(value) => {
                    let received = Received {
                        header,
                        value,
                        received_wall_ns: monotonic_ns(),
                    };
                    self.latest.set(Some(received));
                    self.received.set(self.received.get() + 1);
                    each(&received);
                }
                Err(e) => {
                    self.rejected.set(self.rejected.get() + 1);
                    self.last_rejection.set(Some(e));
                }
            }
        }
    }
}

impl<T: Wire> Input<T> {
    /// `true` if `header` is the other replica's copy of a step this input has (or older):
    /// a sample of a scheduled topic from another process of the same role, not newer.
    fn is_replica_copy(&self, header: &Header) -> bool {
        T::TOPIC.is_some()
            && self.latest.get().is_some_and(|kept| {
                kept.header.publisher_role == header.publisher_role
                    && kept.header.publisher_pid != header.publisher_pid
                    && header.step <= kept.header.step
            })
    }
}

impl<T: Wire> InputPort for Input<T> {
    fn drain(&self) -> Option<(Header, u64)> {
        let mut newest = None;
        while let Ok(Some(sample)) = self.sub.receive() {
            let payload: &T = &sample;
            let received_wall_ns = monotonic_ns();
            let header = *payload.header();
            match payload.decode() {
                Ok(value) => {
                    self.replicas
                        .note_publisher(header.publisher_pid, header.step);
                    let check = self.replicas.check.get();
                    if self.is_replica_copy(&header) {
                        self.replicas
                            .duplicates
                            .set(self.replicas.duplicates.get() + 1);
                        if check {
                            let digest = value_digest::<T>(&value);
                            self.replicas
                                .compare(header.step, header.publisher_pid, digest);
                        }
                        continue;
                    }
                    if check {
                        let digest = value_digest::<T>(&value);
                        self.replicas
                            .remember(header.step, header.publisher_pid, digest);
                    }
                    self.latest.set(Some(Received {
                        header,
                        value,
                        received_wall_ns,
                    }));
                    self.received.set(self.received.get() + 1);
                    newest = Some((header, received_wall_ns));
                }
                Err(e) => {
                    self.rejected.set(self.rejected.get() + 1);
                    self.last_rejection.set(Some(e));
                }
            }
        }
        if newest.is_some() {
            self.stale.set(false);
        }
        newest
    }
    fn has_unread(&self) -> bool {
        self.sub.has_samples().unwrap_or(false)
    }
    fn latest_step(&self) -> Option<u64> {
        self.latest.get().map(|r| r.header.step)
    }
    fn latest_header(&self) -> Option<Header> {
        self.latest.get().map(|r| r.header)
    }
    fn latest_received_wall_ns(&self) -> Option<u64> {
        self.latest.get().map(|r| r.received_wall_ns)
    }
    fn set_stale(&self, stale: bool) -> bool {
        let changed = stale && !self.stale.get();
        self.stale.set(stale);
        if changed {
            self.stale_events.set(self.stale_events.get() + 1);
        }
        changed
    }
    fn topic(&self) -> Option<Topic> {
        T::TOPIC
    }
    fn name(&self) -> &'static str {
        T::NAME
    }
    fn stale_events(&self) -> u64 {
        self.stale_events.get()
    }
    fn is_stale(&self) -> bool {
        self.stale.get()
    }
    fn rejected(&self) -> (u64, Option<UnknownByte>) {
        (self.rejected.get(), self.last_rejection.get())
    }
    fn newest_step_of(&self, pid: u32) -> Option<u64> {
        self.replicas
            .newest
            .get()
            .iter()
            .find(|(p, _)| *p == pid && pid != 0)
            .map(|(_, s)| *s)
    }
    fn duplicates(&self) -> u64 {
        self.replicas.duplicates.get()
    }
    fn check_replicas(&self) {
        self.replicas.check.set(true);
    }
    fn take_divergence(&self) -> Option<(u64, bool)> {
        self.replicas.transition.take()
    }
    fn divergent_steps(&self) -> u64 {
        self.replicas.divergent_steps.get()
    }
    fn note_missing_copy(&self, step: u64) {
        self.replicas.missing(step);
    }
}

/// A subscription outside a stage process (launcher, `rtflight top`, the ground-station
/// endpoint).
pub fn subscribe_standalone<T: Wire>(
    node: &Node<rtflight_msg::Ipc>,
    vehicle: &str,
    suffix: &str,
) -> Result<Input<T>, IpcError> {
    let sub = rtflight_msg::subscriber::<T>(node, vehicle, suffix)?;
    let input = Input {
        sub,
        latest: Cell::new(None),
        stale: Cell::new(false),
        received: Cell::new(0),
        stale_events: Cell::new(0),
        rejected: Cell::new(0),
        last_rejection: Cell::new(None),
        replicas: ReplicaBook::default(),
    };
    // Establish the connection now (a subscriber that never received is skipped).
    input.drain();
    Ok(input)
}

/// A consumer an output wakes: its role (lockstep skips a role that does not run at the
/// step) and the shared notifier of its wake-up.
pub type WakeTarget = (Role, Rc<Notifier<rtflight_msg::Ipc>>);

/// Where a sample comes from, for its header.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Origin {
    /// Physics step.
    pub step: u64,
    /// Originating sensor time in the stack's clock [ns].
    pub timestamp_ns: u64,
    /// CLOCK_MONOTONIC when the originating IMU sample was published [ns].
    pub wall_ns: u64,
    /// Chain offsets so far (see [`Header::chain_ns`]).
    pub chain_ns: [u32; 4],
}

impl Origin {
    /// The origin a stage's outputs carry when it runs step `step` on the sample `header`.
    pub fn from_header(step: u64, header: &Header) -> Self {
        Self {
            step,
            timestamp_ns: header.origin_timestamp_ns,
            wall_ns: header.origin_wall_ns,
            chain_ns: header.chain_ns,
        }
    }
}

/// What became of an output's held sample when the harness flushed it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Flushed {
    /// Nothing was held.
    Nothing,
    /// Sent, with this header.
    Sent(Header),
    /// Not sent: no shared memory to loan.
    Failed,
}

/// What the harness needs of any stage output, whatever its type: the step's sample, held
/// until the harness sends it in the step's publish order ([`Topic::publish_rank`]).
pub trait OutputPort {
    /// Sends the held sample, if any; `corrupt`: with the lowest bit of its first byte after
    /// the header flipped (a chaos run's silent fault in a stateless stage).
    fn flush(&self, corrupt: bool) -> Flushed;
    /// `true` if a sample is held.
    fn holds(&self) -> bool;
    /// The consumers its topic wakes.
    fn wake_targets(&self) -> &[WakeTarget];
    /// Where it goes among its step's outputs (lower first).
    fn publish_rank(&self) -> u8;
}

struct OutputCore<T: Wire> {
    publisher: Pub<T>,
    sequence: Cell<u64>,
    wake: Vec<WakeTarget>,
    role: Role,
    pid: u32,
    held: Cell<Option<(Origin, T::Value)>>,
}

/// A typed publisher that stamps the header and wakes the topic's consumers.
pub struct Output<T: Wire> {
    core: Rc<OutputCore<T>>,
}

impl<T: Wire> Output<T> {
    /// Publishes `value` for `origin` now (no wake-up; see [`notify`](Self::notify)); returns
    /// the header sent, or `None` when the send failed (no memory to loan). A stage publishes
    /// through its step ([`StepContext::publish`](crate::StepContext::publish)) instead.
    pub fn send(&self, origin: Origin, value: &T::Value) -> Option<Header> {
        self.core.send(origin, value)
    }

    /// Holds `value` for `origin` until the harness flushes the step's outputs in their
    /// publish order (a stage publishes through its step,
    /// [`StepContext::publish`](crate::StepContext::publish)).
    pub fn hold(&self, origin: Origin, value: &T::Value) {
        self.core.held.set(Some((origin, *value)));
    }

    /// Wakes every consumer of this topic.
    pub fn notify(&self) {
        for (_, n) in &self.core.wake {
            // A consumer that is gone is not an error of ours.
            let _ = n.notify();
        }
    }

    /// The consumers this output wakes, and their notifiers.
    pub fn wake_targets(&self) -> &[WakeTarget] {
        &self.core.wake
    }

    /// Samples sent.
    pub fn sent(&self) -> u64 {
        self.core.sequence.get()
    }
}

impl<T: Wire> OutputCore<T> {
    fn send(&self, origin: Origin, value: &T::Value) -> Option<Header> {
        self.send_with(origin, value, false)
    }

    fn send_with(&self, origin: Origin, value: &T::Value, corrupt: bool) -> Option<Header> {
        let seq = self.sequence.get();
        self.sequence.set(seq + 1);
        let publish_wall_ns = monotonic_ns();
        let mut chain_ns = origin.chain_ns;
        if let Some(i) = self.role.chain_index()
            && origin.wall_ns > 0
        {
            chain_ns[i] = publish_wall_ns
                .saturating_sub(origin.wall_ns)
                .clamp(1, u64::from(u32::MAX)) as u32;
        }
        let header = Header {
            sequence: seq,
            step: origin.step,
            origin_timestamp_ns: origin.timestamp_ns,
            origin_wall_ns: origin.wall_ns,
            publish_wall_ns,
            chain_ns,
            publisher_pid: self.pid,
            publisher_role: self.role as u8,
            reserved: [0; 3],
        };
        let mut payload = T::encode(header, value);
        if corrupt && std::mem::size_of::<T>() > std::mem::size_of::<Header>() {
            let byte = (&mut payload as *mut T)
                .cast::<u8>()
                .wrapping_add(std::mem::size_of::<Header>());
            // SAFETY: the byte lies inside `payload`, right after its header: the first byte
            // of its first field (every wire struct starts its value with a number there).
            unsafe { *byte ^= 1 };
        }
        rtflight_msg::send_payload(&self.publisher, payload)
            .ok()
            .map(|_| header)
    }
}

impl<T: Wire> OutputPort for OutputCore<T> {
    fn flush(&self, corrupt: bool) -> Flushed {
        match self.held.take() {
            None => Flushed::Nothing,
            Some((origin, value)) => self
                .send_with(origin, &value, corrupt)
                .map_or(Flushed::Failed, Flushed::Sent),
        }
    }
    fn holds(&self) -> bool {
        let held = self.held.take();
        let holds = held.is_some();
        self.held.set(held);
        holds
    }
    fn wake_targets(&self) -> &[WakeTarget] {
        &self.wake
    }
    fn publish_rank(&self) -> u8 {
        T::TOPIC.map_or(0, Topic::publish_rank)
    }
}

impl<T: Wire> UpdateConnections for OutputCore<T> {
    fn update_connections(
        &self,
    ) -> Result<(), iceoryx2::port::update_connections::ConnectionFailure> {
        self.publisher.update_connections()
    }
}

/// A process's node and what the harness reaches through it: the notifiers of the roles it
/// wakes (shared by every output that wakes the same role), every publisher (to hand a
/// restarted subscriber the history), and the inputs and outputs its stage declared.
pub struct Ports {
    role: Role,
    pid: u32,
    vehicle: String,
    node: Node<rtflight_msg::Ipc>,
    notifiers: RefCell<BTreeMap<Role, Rc<Notifier<rtflight_msg::Ipc>>>>,
    publishers: RefCell<Vec<Rc<dyn UpdateConnections>>>,
    stage_inputs: RefCell<Vec<Rc<dyn InputPort>>>,
    stage_outputs: RefCell<Vec<Rc<dyn OutputPort>>>,
}

impl Ports {
    /// The ports of `role` on `node`, for `vehicle`'s services.
    pub fn new(role: Role, vehicle: &str, node: Node<rtflight_msg::Ipc>) -> Self {
        Self {
            role,
            pid: std::process::id(),
            vehicle: vehicle.to_owned(),
            node,
            notifiers: RefCell::new(BTreeMap::new()),
            publishers: RefCell::new(Vec::new()),
            stage_inputs: RefCell::new(Vec::new()),
            stage_outputs: RefCell::new(Vec::new()),
        }
    }

    /// The role.
    pub fn role(&self) -> Role {
        self.role
    }

    /// The vehicle name (topic namespace).
    pub fn vehicle(&self) -> &str {
        &self.vehicle
    }

    /// The iceoryx2 node.
    pub fn node(&self) -> &Node<rtflight_msg::Ipc> {
        &self.node
    }

    /// A subscription to payload `T` that is not an input of the stage (the runtime's own
    /// supervision and lockstep ports): whoever holds it drains it.
    pub fn subscribe<T: Wire>(&self) -> Result<Input<T>, IpcError> {
        self.subscribe_on(T::NAME)
    }

    /// Like [`subscribe`](Self::subscribe), on service `suffix`.
    pub fn subscribe_on<T: Wire>(&self, suffix: &str) -> Result<Input<T>, IpcError> {
        subscribe_standalone(&self.node, &self.vehicle, suffix)
    }

    /// An input of the stage: the harness drains it before every step.
    pub fn stage_input<T: Wire + 'static>(&self) -> Result<Rc<Input<T>>, IpcError> {
        let input = Rc::new(self.subscribe::<T>()?);
        self.stage_inputs
            .borrow_mut()
            .push(input.clone() as Rc<dyn InputPort>);
        Ok(input)
    }

    /// A publisher of payload `T` on service `suffix`; the consumers its topic wakes
    /// ([`Topic::wakes`]) are woken after each step that publishes it. `staged`: a stage
    /// output, sent by the harness in the step's publish order.
    pub fn output_on<T: Wire>(&self, suffix: &str, staged: bool) -> Result<Output<T>, IpcError> {
        let publisher = rtflight_msg::publisher::<T>(&self.node, &self.vehicle, suffix)?;
        let mut wake = Vec::new();
        if let Some(topic) = T::TOPIC {
            for role in Role::ALL {
                if topic.wakes(role) && role != self.role {
                    wake.push((role, self.notifier(role)?));
                }
            }
        }
        let core = Rc::new(OutputCore {
            publisher,
            sequence: Cell::new(0),
            wake,
            role: self.role,
            pid: self.pid,
            held: Cell::new(None),
        });
        self.publishers
            .borrow_mut()
            .push(core.clone() as Rc<dyn UpdateConnections>);
        if staged {
            self.stage_outputs
                .borrow_mut()
                .push(core.clone() as Rc<dyn OutputPort>);
        }
        Ok(Output { core })
    }

    /// The (shared) notifier that wakes `role`.
    pub fn notifier(&self, role: Role) -> Result<Rc<Notifier<rtflight_msg::Ipc>>, IpcError> {
        if let Some(n) = self.notifiers.borrow().get(&role) {
            return Ok(n.clone());
        }
        let n = Rc::new(rtflight_msg::wake_notifier(
            &self.node,
            &self.vehicle,
            role,
        )?);
        self.notifiers.borrow_mut().insert(role, n.clone());
        Ok(n)
    }

    /// Connects every publisher to subscribers that appeared since (a restarted peer),
    /// handing them its last sample: iceoryx2 hands history to a late subscriber only from
    /// the publisher's side.
    pub fn update_connections(&self) {
        for publisher in self.publishers.borrow().iter() {
            let _ = publisher.update_connections();
        }
    }

    /// The stage's declared inputs.
    pub(crate) fn stage_inputs(&self) -> Vec<Rc<dyn InputPort>> {
        self.stage_inputs.borrow().clone()
    }

    /// The stage's outputs in their publish order: by [`Topic::publish_rank`], then in the
    /// order they were opened.
    pub fn stage_outputs_in_publish_order(&self) -> Vec<Rc<dyn OutputPort>> {
        let mut outputs = self.stage_outputs.borrow().clone();
        outputs.sort_by_key(|o| o.publish_rank());
        outputs
    }
}
