//! A started process of the stack: what it flies (configuration, mission, stage parameters,
//! schedule, mode), its node and ports, how it started (fresh, or restarted with what the
//! supervisor handed it), and its real-time set-up, which it takes only once ready so that a
//! restart does not take the CPU from the live stages while it opens its ports.

use crate::args::ProcessArgs;
use crate::clock::monotonic_ns;
use crate::error::StartError;
use crate::loop_ports::{LoopPorts, LoopSettings};
use crate::ports::{Input, Output, Ports};
use crate::realtime::{self, RtReport};
use crate::restore::{self, Restored, SPARE_ENV};
use crate::signals;
use crate::supervision::CheckpointSchedule;
use clap::Parser;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::prelude::*;
use rtflight_config::{Config, Flight, MissionFile, Placement};
use rtflight_laws::schedule::{Role, Schedule};
use rtflight_laws::sim::StackParams;
use rtflight_laws::stages::{Sample, VehicleStatus};
use rtflight_msg::{IpcError, RestoreEnvelope, SafetyRegisters, StartupPhase, Wire};
use std::cell::{Cell, RefCell};
use std::rc::Rc;

pub use crate::tuning::new_tuning;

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
    /// Configuration, every override of the flight applied.
    pub config: Config,
    /// Mission.
    pub mission: MissionFile,
    /// Stage parameters.
    pub params: StackParams,
    /// The shared schedule.
    pub schedule: Schedule,
    /// Lockstep or real-time.
    pub mode: Mode,
    pub(crate) ports: Ports,
    /// Real-time set-up achieved (pinning and priority come at the end of start-up).
    pub(crate) rt: Cell<RtReport>,
    /// Core and priority this process takes once ready.
    pub(crate) placement: Placement,
    /// A spare: started ahead of need, it opens its ports and waits for the supervisor to
    /// hand it a restore envelope (its activation).
    pub(crate) spare: bool,
    pub(crate) name: String,
    /// What the supervisor handed this restarted process.
    pub(crate) restore: RefCell<Option<RestoreEnvelope>>,
    /// The loop's own ports, opened ahead (by a spare before it waits for its activation).
    pub(crate) prepared: RefCell<Option<LoopPorts>>,
    /// Start-up phase times (CLOCK_MONOTONIC): see [`StartupPhase`].
    pub(crate) phases: Cell<[u64; StartupPhase::COUNT]>,
    /// Hash of everything a checkpoint depends on but the stage layout.
    pub(crate) params_hash: u64,
    /// The step of the checkpoint a warm restart restored (an active standby joining in
    /// lockstep runs from the step after it).
    pub(crate) restored_step: Cell<Option<u64>>,
}

impl Process {
    /// Parses the command line, loads everything, creates the node; see
    /// [`start_with`](Self::start_with).
    pub fn start(role: Role) -> Result<Self, StartError> {
        Self::start_with(role, ProcessArgs::parse())
    }

    /// With explicit arguments: the flight (configuration, mission and every override, in
    /// one place), the stage parameters, the restore envelope of a restart, locked memory,
    /// the node. The core and priority come at the end of start-up
    /// ([`become_ready`](Self::become_ready)).
    pub fn start_with(role: Role, mut args: ProcessArgs) -> Result<Self, StartError> {
        let mut phases = [0u64; StartupPhase::COUNT];
        phases[StartupPhase::Main as usize] = monotonic_ns();
        let name = format!("rtflight-{role}");
        crate::startup::prepare(&name, &mut args.stack);
        let Flight { config, mission } = args.stack.load()?;
        let params = config.stack_params(&mission)?;
        phases[StartupPhase::Config as usize] = monotonic_ns();
        let params_hash = restore::fnv1a(
            format!(
                "{params:?}|{:?}|v{}",
                mission.mission,
                rtflight_msg::WIRE_VERSION
            )
            .as_bytes(),
            0,
        );
        let spare = std::env::var_os(SPARE_ENV).is_some();
        let envelope = if spare {
            None
        } else {
            restore::read_restore(role)?
        };
        let placement = placement_in_mode(&config, role, args.stack.realtime);
        let rt = RtReport {
            mlocked: realtime::lock_memory(&name, config.runtime.mlockall),
            ..RtReport::default()
        };
        phases[StartupPhase::Realtime as usize] = monotonic_ns();
        let node = rtflight_msg::create_node(&config.vehicle.name, &name)?;
        // Remove what crashed processes of this vehicle left behind (under a supervisor, the
        // supervisor does, concurrently with this start).
        if signals::supervisor_pid().is_none() {
            node.try_cleanup_dead_nodes();
        }
        phases[StartupPhase::Node as usize] = monotonic_ns();
        Ok(Self {
            role,
            mode: if args.stack.realtime {
                Mode::Realtime
            } else {
                Mode::Lockstep
            },
            ports: Ports::new(role, &config.vehicle.name, node),
            schedule: params.schedule,
            args,
            config,
            mission,
            params,
            rt: Cell::new(rt),
            placement,
            spare,
            name,
            restore: RefCell::new(envelope),
            prepared: RefCell::new(None),
            phases: Cell::new(phases),
            params_hash,
            restored_step: Cell::new(None),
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
        let restored = restore::decide_restore(
            self.restore.borrow().as_ref(),
            self.checkpoint_hash::<S>(),
            stage,
        );
        match &restored {
            Restored::Fresh => {}
            Restored::Warm { step } => {
                self.restored_step.set(Some(*step));
                eprintln!(
                    "{}: warm restart from the checkpoint of step {step}",
                    self.name
                )
            }
            Restored::Cold { reason } if self.role.keeps_state() => {
                eprintln!("{}: cold restart: {reason}", self.name)
            }
            Restored::Cold { .. } => {}
        }
        self.mark_phase(StartupPhase::Restored);
        Ok(restored)
    }

    /// A spare: opens the loop's ports, then waits for the envelope that activates it. A
    /// no-op for any other process, and after the activation.
    pub(crate) fn activate(&self) -> Result<(), StartError> {
        if !self.spare || self.restore.borrow().is_some() {
            return Ok(());
        }
        if self.prepared.borrow().is_none() {
            let ports = LoopPorts::open(&self.ports, &self.loop_settings())?;
            *self.prepared.borrow_mut() = Some(ports);
        }
        match restore::read_envelope(self.role)? {
            Some(envelope) => {
                *self.restore.borrow_mut() = Some(envelope);
                Ok(())
            }
            // The supervisor closed the pipe without activating: it no longer needs a spare.
            None => Err(StartError::Released),
        }
    }

    /// The loop's ports: those a spare opened ahead, or new ones.
    pub(crate) fn loop_ports(&self) -> Result<LoopPorts, StartError> {
        match self.prepared.borrow_mut().take() {
            Some(ports) => Ok(ports),
            None => Ok(LoopPorts::open(&self.ports, &self.loop_settings())?),
        }
    }

    /// What the loop's ports depend on.
    pub(crate) fn loop_settings(&self) -> LoopSettings {
        let step_ns = self.schedule.step_period_ns();
        let lockstep = self.mode == Mode::Lockstep;
        let period_ns = if self.role == Role::Plant {
            step_ns
        } else {
            self.schedule.role_period(self.role) * step_ns
        };
        LoopSettings {
            lockstep,
            hang_timeout_ns: self
                .config
                .supervision(self.role)
                .hang_timeout_ns(period_ns),
            stage: self.role != Role::Plant,
            checkpoints: self.role.keeps_state().then(|| {
                (
                    CheckpointSchedule {
                        hz: self.config.runtime.checkpoint_hz,
                        physics_hz: self.schedule.rates().physics_hz,
                        lockstep,
                    },
                    self.params_hash,
                )
            }),
        }
    }

    /// The end of start-up: takes the configured core and SCHED_FIFO priority.
    pub(crate) fn become_ready(&self) {
        let mut rt = self.rt.get();
        realtime::lock_own_memory(&self.name, rt.mlocked);
        if let Some(core) = self.placement.core {
            rt.pinned = realtime::pin(&self.name, core);
        }
        rt.fifo = realtime::apply_priority(&self.name, self.placement.priority);
        self.rt.set(rt);
        self.mark_phase(StartupPhase::Ready);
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
    pub fn registers_status(&self) -> Option<Sample<VehicleStatus>> {
        self.safety_registers()
            .as_ref()
            .map(restore::registers_status)
    }

    /// `true` if this process is a restart (not the first start of the flight).
    pub fn is_restart(&self) -> bool {
        self.restore.borrow().is_some()
    }

    /// The hash a checkpoint of stage type `S` of this process carries.
    pub fn checkpoint_hash<S>(&self) -> u64 {
        restore::checkpoint_hash::<S>(self.role, self.params_hash)
    }

    pub(crate) fn mark_phase(&self, phase: StartupPhase) {
        let mut p = self.phases.get();
        p[phase as usize] = monotonic_ns();
        self.phases.set(p);
    }

    /// The process name (`rtflight-<role>`).
    pub fn name(&self) -> &str {
        &self.name
    }

    /// The vehicle name (topic namespace).
    pub fn vehicle(&self) -> &str {
        self.ports.vehicle()
    }

    /// The iceoryx2 node.
    pub fn node(&self) -> &Node<rtflight_msg::Ipc> {
        self.ports.node()
    }

    /// The process's ports.
    pub fn ports(&self) -> &Ports {
        &self.ports
    }

    /// An input of the stage: a subscription to payload `T` that the harness drains before
    /// every step (each input is declared once, here).
    pub fn input<T: Wire + 'static>(&self) -> Result<Rc<Input<T>>, IpcError> {
        self.ports.stage_input()
    }

    /// An output of the stage: a publisher of payload `T` on its own service. What a step
    /// publishes on it goes out when the step returns, in the step's publish order
    /// ([`Topic::publish_rank`](rtflight_laws::schedule::Topic::publish_rank)), and wakes the
    /// consumers its topic wakes.
    pub fn output<T: Wire>(&self) -> Result<Output<T>, IpcError> {
        self.output_on(T::NAME)
    }

    /// An output of the stage on service `suffix`.
    pub fn output_on<T: Wire>(&self, suffix: &str) -> Result<Output<T>, IpcError> {
        self.ports.output_on(suffix, true)
    }

    /// The (shared) notifier that wakes `role`.
    pub fn notifier(&self, role: Role) -> Result<Rc<Notifier<rtflight_msg::Ipc>>, IpcError> {
        self.ports.notifier(role)
    }
}

/// Where `role` runs in this mode. Lockstep is a simulation run as fast as the machine
/// allows: at SCHED_FIFO its always-runnable chain would starve everything else on the core
/// (another stack included), so the roles' priorities apply in real-time mode only; placement
/// applies in both. `[runtime] lockstep_priority` puts the whole lockstep stack at one FIFO
/// priority, on a machine given to it (measured: 21.9x real time at the ascending real-time
/// priorities, 21.2x at SCHED_OTHER; at one priority ~10 % less CPU per step).
fn placement_in_mode(config: &Config, role: Role, realtime: bool) -> Placement {
    let mut placement = config.placement(role);
    if !realtime {
        placement.priority = u8::try_from(config.runtime.lockstep_priority).unwrap_or(0);
    }
    placement
}
