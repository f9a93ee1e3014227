//! Start-up common to every process: command line, configuration and mission, real-time
//! set-up, iceoryx2 node, signal handlers — and the typed ports the shells declare.

use crate::args::ProcessArgs;
use crate::realtime::{self, RtReport};
use crate::signals;
use clap::Parser;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::update_connections::UpdateConnections;
use iceoryx2::prelude::*;
use rtflight_config::{Config, MissionFile};
use rtflight_laws::schedule::{Role, Schedule};
use rtflight_laws::sim::StackParams;
use rtflight_msg::{Header, IpcError, Pub, RestoreEnvelope, SafetyRegisters, Sub, Wire};
use std::cell::{Cell, RefCell};
use std::collections::BTreeMap;
use std::fmt;
use std::process::ExitCode;
use std::rc::Rc;

/// Why a process could not start.
#[derive(Debug)]
pub enum StartError {
    /// Configuration or mission rejected.
    Config(rtflight_config::ConfigError),
    /// iceoryx2 set-up failed.
    Ipc(IpcError),
    /// Anything else (I/O, invalid argument).
    Other(String),
    /// A spare the supervisor let go without activating it (not an error).
    Released,
}

impl fmt::Display for StartError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            StartError::Config(e) => write!(f, "{e}"),
            StartError::Ipc(e) => write!(f, "{e}"),
            StartError::Other(e) => f.write_str(e),
            StartError::Released => f.write_str("released by the supervisor"),
        }
    }
}

impl From<rtflight_config::ConfigError> for StartError {
    fn from(e: rtflight_config::ConfigError) -> Self {
        Self::Config(e)
    }
}

impl From<IpcError> for StartError {
    fn from(e: IpcError) -> Self {
        Self::Ipc(e)
    }
}

/// Lockstep (deterministic, as fast as possible) or real-time.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Mode {
    /// The plant advances only when every process finished the step.
    Lockstep,
    /// The plant steps on absolute deadlines.
    Realtime,
}

/// A started process.
pub struct Process {
    /// The role.
    pub role: Role,
    /// Command line.
    pub args: ProcessArgs,
    /// Configuration.
    pub config: Config,
    /// Mission.
    pub mission: MissionFile,
    /// Stage parameters.
    pub params: StackParams,
    /// The shared schedule.
    pub schedule: Schedule,
    /// Lockstep or real-time.
    pub mode: Mode,
    /// Real-time set-up achieved (pinning and priority come at the end of start-up).
    pub(crate) rt: Cell<RtReport>,
    /// Core and priority this process takes once ready.
    pub(crate) placement: rtflight_config::Placement,
    /// A spare: started ahead of need, it opens its ports and waits for the supervisor to
    /// hand it a restore envelope (its activation).
    pub(crate) spare: bool,
    pub(crate) name: String,
    pub(crate) node: Node<rtflight_msg::Ipc>,
    pub(crate) notifiers: RefCell<BTreeMap<Role, Rc<Notifier<rtflight_msg::Ipc>>>>,
    pub(crate) pid: u32,
    /// Every publisher, to connect new subscribers (a restarted peer) and hand them the
    /// history when the supervisor says a peer is ready.
    pub(crate) publishers: RefCell<Vec<Rc<dyn UpdateConnections>>>,
    /// What the supervisor handed this restarted process.
    pub(crate) restore: RefCell<Option<RestoreEnvelope>>,
    /// The harness's ports, opened ahead (by a spare before it waits for its activation).
    pub(crate) harness: RefCell<Option<crate::harness::HarnessPorts>>,
    /// Start-up phase times (CLOCK_MONOTONIC): see [`rtflight_msg::StartupPhase`].
    pub(crate) phases: Cell<[u64; rtflight_msg::STARTUP_PHASES]>,
    /// Hash of everything a checkpoint depends on but the stage layout.
    pub(crate) params_hash: u64,
    /// The stage's inputs, as the shell declared them with [`Process::input`]: the harness
    /// drains exactly these.
    pub(crate) stage_inputs: RefCell<Vec<Rc<dyn InputPort>>>,
}

/// How a stage started.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Restored {
    /// First start of the flight.
    Fresh,
    /// Restarted with the state of the checkpoint taken after `step`.
    Warm {
        /// The checkpoint's step.
        step: u64,
    },
    /// Restarted from scratch (no usable checkpoint); the safety registers, if any, still
    /// apply.
    Cold {
        /// Why not warm.
        reason: String,
    },
}

/// Environment variable that tells a process it is a restart with a restore envelope on its
/// standard input.
pub const RESTORE_ENV: &str = "RTFLIGHT_RESTORE";

/// Environment variable that makes a process a spare: it starts, opens its ports, then
/// waits on its standard input for the restore envelope that activates it.
pub const SPARE_ENV: &str = "RTFLIGHT_SPARE";

/// FNV-1a, 64 bit: a stable hash (the same in every process and build of one source).
pub fn fnv1a(bytes: &[u8], seed: u64) -> u64 {
    let mut h = seed ^ 0xcbf2_9ce4_8422_2325;
    for b in bytes {
        h ^= u64::from(*b);
        h = h.wrapping_mul(0x0100_0000_01b3);
    }
    h
}

impl Process {
    /// Parses the command line, loads everything, applies the real-time set-up, creates the
    /// node and installs the signal handlers.
    pub fn start(role: Role) -> Result<Self, StartError> {
        let args = ProcessArgs::parse();
        Self::start_with(role, args)
    }

    /// As [`start`](Self::start) with explicit arguments.
    pub fn start_with(role: Role, args: ProcessArgs) -> Result<Self, StartError> {
        let mut phases = [0u64; rtflight_msg::STARTUP_PHASES];
        phases[rtflight_msg::StartupPhase::Main as usize] = crate::clock::monotonic_ns();
        signals::install();
        signals::check_parent();
        iceoryx2::prelude::set_log_level(LogLevel::Error);
        let name = format!("rtflight-{}", role.name());
        let mut args = args;
        args.stack.settle_deprecated(&name);
        let rtflight_config::Flight { config, mission } = args.stack.load()?;
        let params = config.stack_params(&mission.mission)?;
        let schedule = params.schedule;
        phases[rtflight_msg::StartupPhase::Config as usize] = crate::clock::monotonic_ns();
        let params_hash = fnv1a(
            format!(
                "{params:?}|{:?}|v{}",
                mission.mission,
                rtflight_msg::WIRE_VERSION
            )
            .as_bytes(),
            0,
        );
        let spare = std::env::var_os(SPARE_ENV).is_some();
        let restore = if spare { None } else { read_restore(role)? };
        // Lockstep is a simulation run as fast as the machine allows: at SCHED_FIFO its
        // always-runnable chain would starve everything else on the core (another stack
        // included), so the roles' priorities apply in real-time mode only; placement applies
        // in both. `[runtime] lockstep_priority` puts the whole lockstep stack at one FIFO
        // priority, on a machine given to it (measured: 21.9x real time at the ascending
        // real-time priorities, 21.2x at SCHED_OTHER; at one priority ~10 % less CPU per step).
        let mut placement = config.placement(role);
        if !args.stack.realtime {
            placement.priority = u8::try_from(config.runtime.lockstep_priority).unwrap_or(0);
        }
        // Memory is locked now; the core and the priority are taken at the end of start-up
        // ([`Process::become_ready`]), so a restart does not take the CPU from the live stages
        // while it opens its ports.
        let rt = RtReport {
            mlocked: realtime::lock_memory(&name, config.runtime.mlockall),
            ..RtReport::default()
        };
        phases[rtflight_msg::StartupPhase::Realtime as usize] = crate::clock::monotonic_ns();
        let node = rtflight_msg::create_node(&config.vehicle.name, &name)?;
        // Remove what crashed processes of this vehicle left behind (under a supervisor, the
        // supervisor does, concurrently with this start).
        if signals::supervisor_pid().is_none() {
            node.try_cleanup_dead_nodes();
        }
        phases[rtflight_msg::StartupPhase::Node as usize] = crate::clock::monotonic_ns();
        Ok(Self {
            role,
            mode: if args.stack.realtime {
                Mode::Realtime
            } else {
                Mode::Lockstep
            },
            args,
            config,
            mission,
            params,
            schedule,
            rt: Cell::new(rt),
            placement,
            spare,
            name,
            node,
            notifiers: RefCell::new(BTreeMap::new()),
            pid: std::process::id(),
            publishers: RefCell::new(Vec::new()),
            restore: RefCell::new(restore),
            harness: RefCell::new(None),
            phases: Cell::new(phases),
            params_hash,
            stage_inputs: RefCell::new(Vec::new()),
        })
    }

    /// Restores `stage` from the checkpoint the supervisor handed this restarted process
    /// (a warm restart), if there is one of this role, parameters and stage layout; says
    /// once on stderr how it started.
    ///
    /// A spare waits here for its activation (the supervisor writes the envelope when the
    /// role it stands in for dies); every other port of the process is open by then.
    pub fn restore<S: serde::de::DeserializeOwned>(
        &self,
        stage: &mut S,
    ) -> Result<Restored, StartError> {
        self.activate()?;
        let restored = decide_restore(
            self.restore.borrow().as_ref(),
            self.checkpoint_hash::<S>(),
            stage,
        );
        match &restored {
            Restored::Fresh => {}
            Restored::Warm { step } => eprintln!(
                "{}: warm restart from the checkpoint of step {step}",
                self.name
            ),
            Restored::Cold { reason } if crate::supervision::is_stateful(self.role) => {
                eprintln!("{}: cold restart: {reason}", self.name)
            }
            Restored::Cold { .. } => {}
        }
        self.mark_phase(rtflight_msg::StartupPhase::Restored);
        Ok(restored)
    }

    /// A spare: opens the harness's ports, then waits for the envelope that activates it.
    /// A no-op for any other process, and after the activation.
    pub(crate) fn activate(&self) -> Result<(), StartError> {
        if !self.spare || self.restore.borrow().is_some() {
            return Ok(());
        }
        if self.harness.borrow().is_none() {
            let ports = crate::harness::HarnessPorts::new(self)?;
            *self.harness.borrow_mut() = Some(ports);
        }
        match read_envelope(self.role)? {
            Some(envelope) => {
                *self.restore.borrow_mut() = Some(envelope);
                Ok(())
            }
            // The supervisor closed the pipe without activating: it no longer needs a spare.
            None => Err(StartError::Released),
        }
    }

    /// The end of start-up: takes the configured core and SCHED_FIFO priority.
    pub(crate) fn become_ready(&self) {
        let mut rt = self.rt.get();
        if let Some(core) = self.placement.core {
            rt.pinned = realtime::pin(&self.name, core);
        }
        rt.fifo = realtime::apply_priority(&self.name, self.placement.priority);
        self.rt.set(rt);
        self.mark_phase(rtflight_msg::StartupPhase::Ready);
    }

    /// Real-time set-up achieved.
    pub fn rt(&self) -> RtReport {
        self.rt.get()
    }

    /// The vehicle's safety registers the supervisor handed this restarted process.
    pub fn safety_registers(&self) -> Option<SafetyRegisters> {
        self.restore.borrow().as_ref().and_then(|e| e.registers)
    }

    /// The vehicle status the safety registers describe, for a restarted stage to use until
    /// the commander's next status arrives (a restart never disarms a flying vehicle).
    pub fn registers_status(
        &self,
    ) -> Option<rtflight_laws::stages::Sample<rtflight_laws::stages::VehicleStatus>> {
        use rtflight_laws::stages::FlightMode;
        let r = self.safety_registers()?;
        let flying = r.armed
            && matches!(
                r.mode,
                FlightMode::Mission
                    | FlightMode::Hold
                    | FlightMode::Land
                    | FlightMode::Takeoff
                    | FlightMode::Return
            );
        Some(rtflight_laws::stages::Sample::new(
            0,
            0,
            rtflight_laws::stages::VehicleStatus {
                armed: r.armed,
                mode: r.mode,
                failsafe: r.failsafe,
                land: rtflight_laws::mission::LandDetected {
                    landed: !flying,
                    maybe_landed: false,
                    ground_contact: false,
                },
                mission: rtflight_laws::mission::MissionProgress {
                    current: r.mission_current,
                    reached: r.mission_reached,
                    ..Default::default()
                },
                mission_completed: false,
                ..Default::default()
            },
        ))
    }

    /// `true` if this process is a restart (not the first start of the flight).
    pub fn is_restart(&self) -> bool {
        self.restore.borrow().is_some()
    }

    /// The hash a checkpoint of stage type `S` of this process carries.
    pub fn checkpoint_hash<S>(&self) -> u64 {
        let layout = format!(
            "{}|{}|{}",
            self.role.name(),
            core::any::type_name::<S>(),
            core::mem::size_of::<S>()
        );
        fnv1a(layout.as_bytes(), self.params_hash)
    }

    pub(crate) fn mark_phase(&self, phase: rtflight_msg::StartupPhase) {
        let mut p = self.phases.get();
        p[phase as usize] = crate::clock::monotonic_ns();
        self.phases.set(p);
    }

    /// The process name (`rtflight-<role>`).
    pub fn name(&self) -> &str {
        &self.name
    }

    /// The vehicle name (topic namespace).
    pub fn vehicle(&self) -> &str {
        &self.config.vehicle.name
    }

    /// The iceoryx2 node.
    pub fn node(&self) -> &Node<rtflight_msg::Ipc> {
        &self.node
    }

    /// An input of the stage: a subscription to payload `T` that the harness drains before
    /// every step (each input is declared once, here).
    pub fn input<T: Wire + 'static>(&self) -> Result<Rc<Input<T>>, IpcError> {
        let input = Rc::new(self.subscribe::<T>()?);
        self.stage_inputs
            .borrow_mut()
            .push(input.clone() as Rc<dyn InputPort>);
        Ok(input)
    }

    /// A subscription to payload `T` that is not an input of the stage (the runtime's own
    /// supervision and lockstep ports): whoever holds it drains it.
    pub(crate) fn subscribe<T: Wire>(&self) -> Result<Input<T>, IpcError> {
        self.subscribe_on(T::NAME)
    }

    /// Like [`subscribe`](Self::subscribe), on service `suffix`.
    pub(crate) fn subscribe_on<T: Wire>(&self, suffix: &str) -> Result<Input<T>, IpcError> {
        subscribe_standalone(&self.node, self.vehicle(), suffix)
    }

    /// A publisher of payload `T` on its own service; the consumers its topic wakes
    /// ([`Topic::wakes`](rtflight_laws::schedule::Topic::wakes)) are woken after each send.
    pub fn output<T: Wire>(&self) -> Result<Output<T>, IpcError> {
        self.output_on(T::NAME)
    }

    /// A publisher of payload `T` on service `suffix`.
    pub fn output_on<T: Wire>(&self, suffix: &str) -> Result<Output<T>, IpcError> {
        let publisher = Rc::new(rtflight_msg::publisher::<T>(
            &self.node,
            self.vehicle(),
            suffix,
        )?);
        self.publishers
            .borrow_mut()
            .push(publisher.clone() as Rc<dyn UpdateConnections>);
        let mut wake = Vec::new();
        if let Some(topic) = T::TOPIC {
            for role in Role::ALL {
                if topic.wakes(role) && role != self.role {
                    wake.push((role, self.notifier(role)?));
                }
            }
        }
        Ok(Output {
            publisher,
            sequence: Cell::new(0),
            wake,
            role: self.role,
            pid: self.pid,
        })
    }

    /// The (shared) notifier that wakes `role`.
    pub fn notifier(&self, role: Role) -> Result<Rc<Notifier<rtflight_msg::Ipc>>, IpcError> {
        if let Some(n) = self.notifiers.borrow().get(&role) {
            return Ok(n.clone());
        }
        let n = Rc::new(rtflight_msg::wake_notifier(
            &self.node,
            self.vehicle(),
            role,
        )?);
        self.notifiers.borrow_mut().insert(role, n.clone());
        Ok(n)
    }
}

/// The ground station's newest gain change on `input` when it is not the one `applied` yet
/// (and every gain in it is finite); `applied` becomes its revision.
pub fn new_tuning(
    input: &Input<rtflight_msg::TuningMsg>,
    applied: &mut u32,
) -> Option<rtflight_laws::stages::Tuning> {
    let t = input
        .latest_received()
        .filter(|t| t.value.revision != *applied)?
        .value
        .tuning()?;
    *applied = t.revision;
    Some(t)
}

/// A subscription outside a stage process (launcher, `rtflight top`).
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
    };
    // Establish the connection now (a subscriber that never received is skipped).
    input.drain();
    Ok(input)
}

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
pub struct Input<T: Wire> {
    sub: Sub<T>,
    latest: Cell<Option<Received<T::Value>>>,
    stale: Cell<bool>,
    received: Cell<u64>,
    stale_events: Cell<u64>,
    rejected: Cell<u64>,
    last_rejection: Cell<Option<rtflight_msg::UnknownByte>>,
}

/// What the harness needs of any input, whatever its type.
pub trait InputPort {
    /// Takes every pending sample; the header and receive time of the newest one, if any.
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
    fn topic(&self) -> Option<rtflight_laws::schedule::Topic>;
    /// Short name for telemetry (the service suffix).
    fn name(&self) -> &'static str;
    /// Number of stale episodes.
    fn stale_events(&self) -> u64;
    /// `true` while the input is stale (its samples withheld).
    fn is_stale(&self) -> bool;
    /// Samples that did not decode (dropped, the latest value kept), and why the last one
    /// did not.
    fn rejected(&self) -> (u64, Option<rtflight_msg::UnknownByte>);
}

impl<T: Wire> Input<T> {
    /// The latest sample if it is fresh: `None` before the first sample, and `None` while
    /// the input is stale (real-time mode: older than its deadline), so that the stage's
    /// documented failsafe takes over. What a law reads.
    pub fn fresh_sample(&self) -> Option<rtflight_laws::stages::Sample<T::Value>> {
        if self.stale.get() {
            return None;
        }
        self.sample_any_age()
    }

    /// The latest sample whatever its age: for inputs whose last value stays in force when
    /// the producer goes quiet (the vehicle status: a silent commander must not disarm a
    /// flying vehicle; its restart rejoins from the topic's last value).
    pub fn sample_any_age(&self) -> Option<rtflight_laws::stages::Sample<T::Value>> {
        self.latest.get().map(|r| {
            rtflight_laws::stages::Sample::new(r.header.step, r.header.origin_timestamp_ns, r.value)
        })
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
}

impl<T: Wire> InputPort for Input<T> {
    fn drain(&self) -> Option<(Header, u64)> {
        let mut newest = None;
        while let Ok(Some(sample)) = self.sub.receive() {
            let payload: &T = &sample;
            let received_wall_ns = crate::clock::monotonic_ns();
            let header = *payload.header();
            match payload.decode() {
                Ok(value) => {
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
    fn topic(&self) -> Option<rtflight_laws::schedule::Topic> {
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
    fn rejected(&self) -> (u64, Option<rtflight_msg::UnknownByte>) {
        (self.rejected.get(), self.last_rejection.get())
    }
}

/// A consumer an output wakes: its role (lockstep skips a role that does not run at the
/// step) and the shared notifier of its wake-up.
pub type WakeTarget = (Role, Rc<Notifier<rtflight_msg::Ipc>>);

/// A typed publisher that stamps the header and wakes the topic's consumers.
pub struct Output<T: Wire> {
    publisher: Rc<Pub<T>>,
    sequence: Cell<u64>,
    wake: Vec<WakeTarget>,
    role: Role,
    pid: u32,
}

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

impl<T: Wire> Output<T> {
    /// Publishes `value` for `origin` (no wake-up; see [`notify`](Self::notify)); returns the
    /// header sent, or `None` when the send failed (no memory to loan).
    pub fn send(&self, origin: Origin, value: &T::Value) -> Option<Header> {
        let seq = self.sequence.get();
        self.sequence.set(seq + 1);
        let publish_wall_ns = crate::clock::monotonic_ns();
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
        rtflight_msg::send(&self.publisher, header, value)
            .ok()
            .map(|_| header)
    }

    /// Wakes every consumer of this topic.
    pub fn notify(&self) {
        for (_, n) in &self.wake {
            // A consumer that is gone is not an error of ours.
            let _ = n.notify();
        }
    }

    /// The consumers this output wakes, and their notifiers.
    pub fn wake_targets(&self) -> &[WakeTarget] {
        &self.wake
    }

    /// Samples sent.
    pub fn sent(&self) -> u64 {
        self.sequence.get()
    }
}

/// What a (re)started stage does with what the supervisor handed it: restores `stage` from
/// a checkpoint of the expected hash (configuration, mission, wire version and stage layout),
/// and refuses any other — a cold start that says why.
pub fn decide_restore<S: serde::de::DeserializeOwned>(
    envelope: Option<&RestoreEnvelope>,
    expected_hash: u64,
    stage: &mut S,
) -> Restored {
    match envelope {
        None => Restored::Fresh,
        Some(envelope) => match &envelope.checkpoint {
            None => Restored::Cold {
                reason: "no checkpoint (warm_restart = false, or none was taken)".to_owned(),
            },
            Some(c) if c.params_hash != expected_hash => Restored::Cold {
                reason: format!(
                    "the checkpoint of step {} was taken with another configuration, mission or build (hash {:016x}, expected {:016x})",
                    c.header.step, c.params_hash, expected_hash
                ),
            },
            Some(c) => match postcard::from_bytes::<S>(c.bytes()) {
                Ok(state) => {
                    *stage = state;
                    Restored::Warm {
                        step: c.header.step,
                    }
                }
                Err(e) => Restored::Cold {
                    reason: format!(
                        "the checkpoint of step {} does not decode: {e}",
                        c.header.step
                    ),
                },
            },
        },
    }
}

/// Reads the restore envelope from standard input when the supervisor says there is one.
fn read_restore(role: Role) -> Result<Option<RestoreEnvelope>, StartError> {
    if std::env::var_os(RESTORE_ENV).is_none() {
        return Ok(None);
    }
    read_envelope(role)?
        .map(Some)
        .ok_or_else(|| StartError::Other("the restore envelope is empty".to_owned()))
}

/// Reads standard input to its end and decodes the envelope (`None`: nothing was written).
/// A signal (stop request, or the supervisor's death) ends the wait.
fn read_envelope(role: Role) -> Result<Option<RestoreEnvelope>, StartError> {
    use std::io::Read;
    let mut bytes = Vec::new();
    let mut stdin = std::io::stdin().lock();
    let mut chunk = [0u8; 4096];
    loop {
        match stdin.read(&mut chunk) {
            Ok(0) => break,
            Ok(n) if bytes.len() + n <= 1 << 20 => bytes.extend_from_slice(&chunk[..n]),
            Ok(_) => {
                return Err(StartError::Other(
                    "the restore envelope is too large".to_owned(),
                ));
            }
            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {
                if signals::stop_requested() || signals::orphaned() {
                    return Err(StartError::Released);
                }
            }
            Err(e) => {
                return Err(StartError::Other(format!(
                    "cannot read the restore envelope: {e}"
                )));
            }
        }
    }
    if bytes.is_empty() {
        return Ok(None);
    }
    let envelope = RestoreEnvelope::decode(&bytes)
        .map_err(|e| StartError::Other(format!("bad restore envelope: {e}")))?;
    if envelope.role != role {
        return Err(StartError::Other(format!(
            "the restore envelope is for the {} role",
            envelope.role
        )));
    }
    Ok(Some(envelope))
}

/// Runs `body` as the process `role`: errors in start-up or in the loop end the process with
/// one message and exit status 2.
pub fn main_with(role: Role, body: impl FnOnce(Process) -> Result<(), StartError>) -> ExitCode {
    let name = format!("rtflight-{}", role.name());
    let result = Process::start(role).and_then(body);
    match result {
        Ok(()) | Err(StartError::Released) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("{name}: {e}");
            ExitCode::from(2)
        }
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::panic)]
    use super::*;
    use rtflight_msg::{Checkpoint, MAX_CHECKPOINT_BYTES};

    fn envelope(hash: u64, state: &[u8]) -> RestoreEnvelope {
        let mut c = Box::new(Checkpoint {
            header: Header {
                step: 400,
                ..Header::default()
            },
            params_hash: hash,
            role: Role::Attitude as u8,
            reserved: [0; 3],
            len: state.len() as u32,
            state: [0; MAX_CHECKPOINT_BYTES],
        });
        c.state[..state.len()].copy_from_slice(state);
        RestoreEnvelope {
            role: Role::Attitude,
            checkpoint: Some(c),
            registers: None,
        }
    }

    #[test]
    fn a_checkpoint_of_the_expected_hash_restores_the_stage() {
        let mut buffer = [0u8; 64];
        let bytes = postcard::to_slice(&(7u32, -1.5f32), &mut buffer)
            .unwrap()
            .to_vec();
        let mut stage = (0u32, 0f32);
        let r = decide_restore(Some(&envelope(42, &bytes)), 42, &mut stage);
        assert_eq!(r, Restored::Warm { step: 400 });
        assert_eq!(stage, (7, -1.5));
    }

    #[test]
    fn a_checkpoint_of_another_configuration_or_build_is_refused_and_nothing_changes() {
        let mut buffer = [0u8; 64];
        let bytes = postcard::to_slice(&(7u32, -1.5f32), &mut buffer)
            .unwrap()
            .to_vec();
        let mut stage = (1u32, 2f32);
        let r = decide_restore(Some(&envelope(41, &bytes)), 42, &mut stage);
        let Restored::Cold { reason } = r else {
            panic!("{r:?}")
        };
        assert!(
            reason.contains("another configuration, mission or build"),
            "{reason}"
        );
        assert_eq!(stage, (1, 2.0), "a refused checkpoint changed the stage");
        // Bytes that do not decode: refused too.
        let r = decide_restore(Some(&envelope(42, &[0xff])), 42, &mut stage);
        assert!(
            matches!(r, Restored::Cold { ref reason } if reason.contains("does not decode")),
            "{r:?}"
        );
        assert_eq!(stage, (1, 2.0));
        // No checkpoint: cold; no envelope at all: a first start.
        let mut empty = envelope(42, &[]);
        empty.checkpoint = None;
        assert!(matches!(
            decide_restore(Some(&empty), 42, &mut stage),
            Restored::Cold { .. }
        ));
        assert_eq!(decide_restore(None, 42, &mut stage), Restored::Fresh);
    }
}
