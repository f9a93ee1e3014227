//! rtflight-gcs: the ground-station endpoint (PX4's `mavlink` module). One MAVLink
//! component (system MAV_SYS_ID, component 1, MAV_TYPE_QUADROTOR) on every `[gcs]` link:
//! it streams the stack's state as telemetry, and hands the operator's commands, missions
//! and gain changes to the stack over iceoryx2. It is its own process so that a broken or
//! hostile link cannot take the commander down; killed and restarted, it finds the current
//! mission and gains on their topics and resumes the links.

mod core;
mod params;

use crate::core::{Core, Effects, Store, To};
use clap::Parser;
use iceoryx2::prelude::*;
use rtflight_laws::schedule::Role;
use rtflight_link::gcs::telemetry::VehicleView;
use rtflight_link::{Link, LinkOptions, Signing};
use rtflight_msg as msg;
use rtflight_msg::Wire;
use rtflight_runtime::ports::subscribe_standalone;
use rtflight_runtime::{
    Auxiliary, AuxiliaryArgs, Input, InputPort, ProcessError, StackArgs, StartError, signals,
};
use std::process::ExitCode;
use std::time::{Duration, Instant};

/// Loop period: telemetry up to 100 Hz, command and mission replies within 5 ms.
const TICK: Duration = Duration::from_millis(5);

#[derive(Parser, Debug)]
#[command(
    name = "rtflight-gcs",
    about = "rtflight's ground-station endpoint (MAVLink)"
)]
struct Args {
    /// What is flown (`--mission`: the mission loaded at start-up, TOML or a
    /// QGroundControl .plan).
    #[command(flatten)]
    stack: StackArgs,
}

impl AuxiliaryArgs for Args {
    fn stack(&mut self) -> &mut StackArgs {
        &mut self.stack
    }
}

/// The stack's topics the endpoint reads and writes.
struct Bus {
    status: Input<msg::VehicleStatus>,
    local: Input<msg::LocalPosition>,
    global: Input<msg::GlobalPosition>,
    attitude: Input<msg::Attitude>,
    rates: Input<msg::AngularVelocity>,
    gps: Input<msg::Gps>,
    attitude_setpoint: Input<msg::AttitudeSetpoint>,
    supervisor: Input<msg::SupervisorState>,
    statuses: Vec<Input<msg::ProcessStatus>>,
    commands_in: Input<msg::OperatorCommand>,
    plan_in: Input<msg::MissionPlan>,
    fence_in: Input<msg::FencePlan>,
    tuning_in: Input<msg::TuningMsg>,
    command: msg::Pub<msg::OperatorCommand>,
    plan: msg::Pub<msg::MissionPlan>,
    fence: msg::Pub<msg::FencePlan>,
    tuning: msg::Pub<msg::TuningMsg>,
    offboard: msg::Pub<msg::OffboardSetpoint>,
    sensor_fault: msg::Pub<msg::SensorFaultRequest>,
}

impl Bus {
    fn open(node: &Node<rtflight_msg::Ipc>, vehicle: &str) -> Result<Self, msg::IpcError> {
        Ok(Self {
            status: subscribe_standalone(node, vehicle, msg::VehicleStatus::NAME)?,
            local: subscribe_standalone(node, vehicle, msg::LocalPosition::NAME)?,
            global: subscribe_standalone(node, vehicle, msg::GlobalPosition::NAME)?,
            attitude: subscribe_standalone(node, vehicle, msg::Attitude::NAME)?,
            rates: subscribe_standalone(node, vehicle, msg::AngularVelocity::NAME)?,
            gps: subscribe_standalone(node, vehicle, msg::Gps::NAME)?,
            attitude_setpoint: subscribe_standalone(node, vehicle, msg::AttitudeSetpoint::NAME)?,
            supervisor: subscribe_standalone(node, vehicle, msg::SupervisorState::NAME)?,
            statuses: [Role::Position, Role::Attitude]
                .iter()
                .map(|r| subscribe_standalone(node, vehicle, &msg::status_suffix(*r)))
                .collect::<Result<_, _>>()?,
            commands_in: subscribe_standalone(node, vehicle, msg::OperatorCommand::NAME)?,
            plan_in: subscribe_standalone(node, vehicle, msg::MissionPlan::NAME)?,
            fence_in: subscribe_standalone(node, vehicle, msg::FencePlan::NAME)?,
            tuning_in: subscribe_standalone(node, vehicle, msg::TuningMsg::NAME)?,
            command: msg::publisher(node, vehicle, msg::OperatorCommand::NAME)?,
            plan: msg::publisher(node, vehicle, msg::MissionPlan::NAME)?,
            fence: msg::publisher(node, vehicle, msg::FencePlan::NAME)?,
            tuning: msg::publisher(node, vehicle, msg::TuningMsg::NAME)?,
            offboard: msg::publisher(node, vehicle, msg::OffboardSetpoint::NAME)?,
            sensor_fault: msg::publisher(
                node,
                vehicle,
                <msg::SensorFaultRequest as msg::Wire>::NAME,
            )?,
        })
    }

    fn drain(&self) {
        let inputs: [&dyn InputPort; 13] = [
            &self.status,
            &self.local,
            &self.global,
            &self.attitude,
            &self.rates,
            &self.gps,
            &self.attitude_setpoint,
            &self.supervisor,
            &self.commands_in,
            &self.plan_in,
            &self.fence_in,
            &self.tuning_in,
            &self.statuses[0],
        ];
        for i in inputs {
            i.drain();
        }
        self.statuses[1].drain();
    }

    fn view(&self, store: &Store, supervisor_degraded: bool) -> VehicleView {
        let status = self.status.latest_received().map(|s| s.value);
        VehicleView {
            status,
            local: self.local.latest_received().map(|s| s.value),
            global: self.global.latest_received().map(|s| s.value),
            attitude: self.attitude.latest_received().map(|s| s.value.q),
            rates: self.rates.latest_received().map(|s| s.value.xyz),
            gps: self.gps.latest_received().map(|s| s.value),
            thrust: self
                .attitude_setpoint
                .latest_received()
                .map(|s| -s.value.thrust_body.z),
            stack_degraded: supervisor_degraded,
            mission_id: store.id,
            current_command: status
                .and_then(|s| store.items.get(usize::from(s.mission.current)))
                .map(|i| i.command),
        }
    }
}

fn header() -> msg::Header {
    msg::Header {
        publisher_pid: std::process::id(),
        publish_wall_ns: rtflight_runtime::clock::monotonic_ns(),
        ..msg::Header::default()
    }
}

fn main() -> ExitCode {
    rtflight_runtime::auxiliary_main::<Args>("rtflight-gcs", run)
}

fn run(aux: Auxiliary<Args>) -> Result<(), ProcessError> {
    let rtflight_config::Flight { config, mission } = aux.flight;
    let gcs = config.gcs_links()?;
    let vehicle = config.vehicle.name.clone();
    let node = aux.node;
    let bus = Bus::open(&node, &vehicle)?;
    // Give the history of every topic a moment to arrive (a restarted endpoint resumes).
    let settle = Instant::now();
    while settle.elapsed() < Duration::from_millis(200) {
        bus.drain();
        std::thread::sleep(Duration::from_millis(10));
    }

    // The plans a download returns: the last ones uploaded, or the start-up ones.
    let mut store = Store::default();
    match bus.plan_in.latest_received() {
        Some(p) => {
            store.items = p.value.raw_items().collect();
            store.id = p.value.id;
            store.mission = p.value.mission().ok();
        }
        None => {
            store.items = match &mission.raw {
                Some(raw) => raw.clone(),
                None => core::items_of(
                    &mission.mission,
                    config.plant.home_lat,
                    config.plant.home_lon,
                ),
            };
            store.mission = Some(mission.mission);
        }
    }
    match bus.fence_in.latest_received() {
        Some(f) => {
            store.fence_items = f.value.fence_raw_items().collect();
            store.rally_items = f.value.rally_raw_items().collect();
            store.fence = f.value.fence().unwrap_or_default();
            store.rally = f.value.rally().unwrap_or_default();
            store.fence_id = f.value.id;
        }
        None => {
            store.fence = mission.fence;
            store.rally = mission.rally;
            store.fence_items = core::fence_items_of(&mission.fence);
            store.rally_items = core::rally_items_of(&mission.rally);
        }
    }
    let params = params::Params::new(config.clone());
    let mut core = Core::new(
        gcs.system_id,
        gcs.links.len(),
        gcs.accept_system_ids.clone(),
        params,
        store,
    );
    if let Some(t) = bus
        .tuning_in
        .latest_received()
        .and_then(|t| t.value.tuning())
    {
        core.adopt_tuning(&t);
    }
    core.last_sequence = bus
        .commands_in
        .latest_received()
        .map_or(0, |c| c.value.sequence);

    let links: Vec<Link> = gcs
        .links
        .iter()
        .enumerate()
        .map(|(i, endpoint)| {
            let mut options = LinkOptions::new(gcs.system_id, core::COMPONENT_ID);
            options.heartbeats = false;
            options.signing = gcs.signing_key.map(|key| Signing {
                key,
                link_id: i as u8,
            });
            Link::open(endpoint.clone(), options)
        })
        .collect::<Result<_, _>>()
        .map_err(|reason| StartError::Link {
            what: "a ground-station link",
            reason,
        })?;
    eprintln!(
        "rtflight-gcs: system {} component {} on {}",
        gcs.system_id,
        core::COMPONENT_ID,
        gcs.links
            .iter()
            .map(ToString::to_string)
            .collect::<Vec<_>>()
            .join(", ")
    );

    let start = Instant::now();
    let mut fx = Effects::default();
    while !signals::stop_requested() && !signals::orphaned() {
        let tick_start = Instant::now();
        bus.drain();
        let supervisor = bus.supervisor.latest_received().map(|s| s.value);
        let degraded = supervisor.is_some_and(|s| s.any_given_up());
        let view = bus.view(&core.store, degraded);
        let now_ns = start.elapsed().as_nanos() as u64;
        for (i, link) in links.iter().enumerate() {
            // Bounded per tick: a flood on one link cannot starve the others.
            for _ in 0..64 {
                let Some((h, m)) = link.try_recv() else { break };
                core.handle(now_ns, i, &h, &m, &view, &mut fx);
            }
        }
        let applied = (
            bus.statuses[0]
                .latest_received()
                .map_or(0, |s| s.value.tuning_revision),
            bus.statuses[1]
                .latest_received()
                .map_or(0, |s| s.value.tuning_revision),
        );
        let supervision = supervisor.map(|s| {
            let mut restarts = [0u32; Role::COUNT];
            let mut given_up = [false; Role::COUNT];
            for r in Role::ALL {
                restarts[r as usize] = s.role(r).restarts;
                given_up[r as usize] = s.role(r).supervised() == Ok(msg::Supervised::GivenUp);
            }
            (restarts, given_up)
        });
        let drop_rate = links
            .iter()
            .map(|l| {
                let s = l.stats();
                (s.inbox_dropped * 10_000 / s.received.max(1)).min(10_000) as u16
            })
            .max()
            .unwrap_or(0);
        core.tick(
            now_ns,
            start.elapsed().as_millis() as u32,
            &view,
            applied,
            supervision,
            drop_rate,
            &mut fx,
        );
        apply(&bus, &links, &mut fx);
        let spent = tick_start.elapsed();
        if spent < TICK {
            std::thread::sleep(TICK - spent);
        }
    }
    let c = core.counters;
    let unsigned: u64 = links.iter().map(|l| l.stats().unsigned_dropped).sum();
    eprintln!(
        "rtflight-gcs: {} commands ({} retries, {} refused senders), {} offboard setpoints ({} refused), {} unsigned frames dropped",
        c.commands, c.retries, c.refused_senders, c.offboard_accepted, c.offboard_refused, unsigned
    );
    Ok(())
}

/// Does what the core asked: sends, and publishes to the stack.
fn apply(bus: &Bus, links: &[Link], fx: &mut Effects) {
    for (to, m) in fx.send.drain(..) {
        match to {
            To::Link(i) => {
                if let Some(l) = links.get(i) {
                    l.send(&m);
                }
            }
            To::All => {
                for l in links {
                    l.send(&m);
                }
            }
        }
    }
    if let Some((id, mission, raw)) = fx.mission.take() {
        let plan = msg::MissionPlan::new(id, &mission, &raw);
        let _ = msg::send(&bus.plan, header(), &plan);
    }
    if let Some(id) = fx.cleared.take() {
        let plan = msg::MissionPlan::cleared(id);
        let _ = msg::send(&bus.plan, header(), &plan);
    }
    if let Some(f) = fx.fence.take() {
        let plan = msg::FencePlan::new(f.id, &f.fence, &f.rally, &f.fence_items, &f.rally_items);
        let _ = msg::send(&bus.fence, header(), &plan);
    }
    if let Some(t) = fx.tuning.take() {
        let _ = msg::send(&bus.tuning, header(), &msg::TuningMsg::new(&t));
    }
    if let Some(sp) = fx.offboard.take() {
        let _ = msg::send(&bus.offboard, header(), &sp);
    }
    if let Some(c) = fx.command.take() {
        let _ = msg::send(&bus.command, header(), &c);
    }
    if let Some((sensor, instance, failure)) = fx.sensor_fault.take() {
        // As PX4's: until the ground station ends it (`ok`).
        let request = msg::SensorFaultRequest::new(sensor, instance, failure, 0);
        let _ = msg::send(&bus.sensor_fault, header(), &request);
    }
}
