//! The endpoint's protocol core, without I/O: a received message (or the passing of time)
//! and the stack's state in, [`Effects`] out — replies per link, broadcasts, and what to
//! hand the stack (an operator command, a mission, a tuning). The shell in `main.rs` does
//! the sending; unit tests and the receive-path property test drive this directly.

#![allow(
    deprecated,
    reason = "deployed ground stations still send the legacy messages (MISSION_REQUEST, MISSION_SET_CURRENT) and expect PROTOCOL_VERSION: they are answered"
)]

use crate::params::{self, Params, SetOutcome};
use mavlink::MavHeader;
use mavlink::dialects::common::{
    AUTOPILOT_VERSION_DATA, COMMAND_ACK_DATA, MISSION_ITEM_REACHED_DATA, MavCmd, MavMessage,
    MavMissionResult, MavProtocolCapability, MavResult, MavSeverity, PROTOCOL_VERSION_DATA,
    STATUSTEXT_DATA,
};
use rtflight_laws::mission::fence_items::{fence_from_raw, rally_from_raw};
use rtflight_laws::mission::geofence::{
    FenceBounds, GeoPoint, Geofence, RallyPoints, mission_violation,
};
use rtflight_laws::mission::mavlink_items::{RawItem, is_payload, mission_from_raw};
use rtflight_laws::mission::{MAX_MISSION_ITEMS, Mission};
use rtflight_laws::mission::{NONE_REACHED, OffboardLimits, OffboardRefusal, OffboardSetpoint};
use rtflight_laws::model::sensor_faults::{Failure, FaultySensor};
use rtflight_laws::schedule::Role;
use rtflight_laws::stages::{CommandResult, FlightMode, OperatorCommand, Tuning, VehicleStatus};
use rtflight_link::gcs::commands::{self, CommandKey, CommandParams, Dedup, Request, Seen};
use rtflight_link::gcs::mission::{MissionProtocol, MissionStore, Peer, Plan, Upload};
use rtflight_link::gcs::offboard::{self, VehicleFrame};
use rtflight_link::gcs::telemetry::{self, Streams, VehicleView};
use std::collections::VecDeque;

/// Our component id: the autopilot (QGroundControl only makes a vehicle of component 1).
pub const COMPONENT_ID: u8 = 1;
/// A command the commander has not answered after this long fails [ns].
pub const COMMAND_TIMEOUT_NS: u64 = 3_000_000_000;
/// A live parameter change not confirmed by the stages after this long is reported [ns].
pub const PARAM_TIMEOUT_NS: u64 = 2_000_000_000;

/// Where a message goes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum To {
    /// The link it came from.
    Link(usize),
    /// Every link.
    All,
}

/// What the shell must do after a call.
#[derive(Debug, Default)]
pub struct Effects {
    /// Messages to send.
    pub send: Vec<(To, MavMessage)>,
    /// An operator command to publish.
    pub command: Option<OperatorCommand>,
    /// A mission to publish (validated), with the items as uploaded and its id.
    pub mission: Option<(u32, Mission, Vec<RawItem>)>,
    /// A cleared mission to publish, with its id.
    pub cleared: Option<u32>,
    /// New fence and rally points to publish (validated).
    pub fence: Option<FenceUpdate>,
    /// A tuning to publish.
    pub tuning: Option<Tuning>,
    /// An offboard setpoint to publish (accepted: local NED, within the limits).
    pub offboard: Option<OffboardSetpoint>,
    /// A sensor fault for the plant to inject (MAV_CMD_INJECT_FAILURE, SYS_FAILURE_EN on).
    pub sensor_fault: Option<(FaultySensor, u8, Failure)>,
}

/// The fence and rally points to publish, with the items as uploaded.
#[derive(Debug, Clone, PartialEq)]
pub struct FenceUpdate {
    /// Identity.
    pub id: u32,
    /// The fence.
    pub fence: Geofence,
    /// The rally points.
    pub rally: RallyPoints,
    /// The fence items.
    pub fence_items: Vec<RawItem>,
    /// The rally items.
    pub rally_items: Vec<RawItem>,
}

/// The plans a download returns, and what the endpoint checks uploads against.
#[derive(Debug, Clone, Default)]
pub struct Store {
    /// Mission items as uploaded (or derived from the start-up mission).
    pub items: Vec<RawItem>,
    /// The mission's opaque id.
    pub id: u32,
    /// Current item.
    pub current: u16,
    /// The mission, validated (what a fence upload is checked against).
    pub mission: Option<Mission>,
    /// Fence items as uploaded (or derived from the plan file's fence).
    pub fence_items: Vec<RawItem>,
    /// Rally items as uploaded (or derived from the plan file's).
    pub rally_items: Vec<RawItem>,
    /// The fence.
    pub fence: Geofence,
    /// The rally points.
    pub rally: RallyPoints,
    /// The fence and rally points' opaque id.
    pub fence_id: u32,
}

impl Store {
    fn fence_update(&self) -> FenceUpdate {
        FenceUpdate {
            id: self.fence_id,
            fence: self.fence,
            rally: self.rally,
            fence_items: self.fence_items.clone(),
            rally_items: self.rally_items.clone(),
        }
    }
}

impl MissionStore for Store {
    fn items(&self, plan: Plan) -> &[RawItem] {
        match plan {
            Plan::Mission => &self.items,
            Plan::Fence => &self.fence_items,
            Plan::Rally => &self.rally_items,
        }
    }
    fn id(&self, plan: Plan) -> u32 {
        match plan {
            Plan::Mission => self.id,
            Plan::Fence | Plan::Rally => self.fence_id,
        }
    }
    fn current(&self) -> u16 {
        self.current
    }
}

/// A command queued for the commander.
#[derive(Debug, Clone, Copy)]
struct Queued {
    link: usize,
    peer: Peer,
    command: MavCmd,
    key: CommandKey,
    operator: OperatorCommand,
    /// Answer with COMMAND_ACK (not for the legacy MISSION_SET_CURRENT message).
    acked: bool,
}

/// The command the commander is working on.
#[derive(Debug, Clone, Copy)]
struct InFlight {
    queued: Queued,
    sequence: u32,
    sent_ns: u64,
}

/// A live parameter change waiting for the stages.
#[derive(Debug, Clone)]
struct PendingParam {
    index: usize,
    revision: u32,
    since_ns: u64,
}

/// Counters for the report.
#[derive(Debug, Clone, Copy, Default)]
pub struct Counters {
    /// Commands received.
    pub commands: u64,
    /// Retries recognised (not executed again).
    pub retries: u64,
    /// Commands refused because of the sender's system id.
    pub refused_senders: u64,
    /// Messages for another system, ignored.
    pub not_for_us: u64,
    /// Offboard setpoints accepted.
    pub offboard_accepted: u64,
    /// Offboard setpoints refused (their frame, fields or limits; or their sender).
    pub offboard_refused: u64,
}

/// At most one STATUSTEXT per link about refused offboard setpoints this often [ns]: a
/// program streaming at 50 Hz is told, not flooded.
pub const OFFBOARD_WARNING_INTERVAL_NS: u64 = 1_000_000_000;

/// The protocol core.
pub struct Core {
    system_id: u8,
    accept: Vec<u8>,
    streams: Vec<Streams>,
    missions: Vec<MissionProtocol>,
    /// The mission a download returns.
    pub store: Store,
    dedup: Dedup<MavResult>,
    queue: VecDeque<Queued>,
    in_flight: Option<InFlight>,
    /// Sequence numbers of operator commands go above this.
    pub last_sequence: u32,
    params: Params,
    pending_param: Option<PendingParam>,
    revision: u32,
    last_status: Option<VehicleStatus>,
    restarts: [u32; Role::COUNT],
    given_up: [bool; Role::COUNT],
    statustext_id: u16,
    /// Counters.
    pub counters: Counters,
    /// What an offboard setpoint may ask.
    offboard_limits: OffboardLimits,
    /// Sequence of the last accepted offboard setpoint.
    offboard_sequence: u32,
    /// When each link was last told of a refused setpoint.
    offboard_warned_ns: Vec<Option<u64>>,
}

/// STATUSTEXT `text`, in 50-byte chunks sharing an id when longer (MAVLink 2's `id` and
/// `chunk_seq`); `id` is 0 for a single chunk.
fn statustexts(severity: MavSeverity, text: &str, id: u16) -> Vec<MavMessage> {
    let bytes = text.as_bytes();
    if bytes.len() <= 50 {
        return vec![chunk(severity, bytes, 0, 0)];
    }
    bytes
        .chunks(50)
        .enumerate()
        .map(|(i, c)| chunk(severity, c, id.max(1), i as u8))
        .chain(
            // A text of a whole number of chunks ends with an empty one.
            bytes
                .len()
                .is_multiple_of(50)
                .then(|| chunk(severity, &[], id.max(1), (bytes.len() / 50) as u8)),
        )
        .collect()
}

fn chunk(severity: MavSeverity, bytes: &[u8], id: u16, chunk_seq: u8) -> MavMessage {
    let mut text = [0u8; 50];
    text[..bytes.len()].copy_from_slice(bytes);
    MavMessage::STATUSTEXT(STATUSTEXT_DATA {
        severity,
        text: mavlink::types::CharArray::new(text),
        id,
        chunk_seq,
    })
}

fn ack(command: MavCmd, result: MavResult, peer: Peer) -> MavMessage {
    MavMessage::COMMAND_ACK(COMMAND_ACK_DATA {
        command,
        result,
        progress: 0,
        result_param2: 0,
        target_system: peer.system,
        target_component: peer.component,
    })
}

fn result_of(r: CommandResult) -> MavResult {
    match r {
        CommandResult::Accepted => MavResult::MAV_RESULT_ACCEPTED,
        // Checks that pass by waiting (the estimate settles, the output board answers).
        CommandResult::NotSettled
        | CommandResult::OutputsNotConnected
        | CommandResult::SensorsNotSynced
        | CommandResult::SensorMissing
        | CommandResult::NotStill
        | CommandResult::NoOffboardSignal => MavResult::MAV_RESULT_TEMPORARILY_REJECTED,
        CommandResult::Pending => MavResult::MAV_RESULT_IN_PROGRESS,
        _ => MavResult::MAV_RESULT_DENIED,
    }
}

/// AUTOPILOT_VERSION: MAVLink 2, MISSION_INT, COMMAND_INT, bytewise parameter encoding.
pub fn autopilot_version(system_id: u8) -> MavMessage {
    let version = env!("CARGO_PKG_VERSION");
    let mut parts = version.split('.').map(|p| p.parse::<u32>().unwrap_or(0));
    let (major, minor, patch) = (
        parts.next().unwrap_or(0),
        parts.next().unwrap_or(0),
        parts.next().unwrap_or(0),
    );
    MavMessage::AUTOPILOT_VERSION(AUTOPILOT_VERSION_DATA {
        capabilities: MavProtocolCapability::MAV_PROTOCOL_CAPABILITY_MAVLINK2
            | MavProtocolCapability::MAV_PROTOCOL_CAPABILITY_MISSION_INT
            | MavProtocolCapability::MAV_PROTOCOL_CAPABILITY_MISSION_FENCE
            | MavProtocolCapability::MAV_PROTOCOL_CAPABILITY_MISSION_RALLY
            | MavProtocolCapability::MAV_PROTOCOL_CAPABILITY_COMMAND_INT
            | MavProtocolCapability::MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE
            | MavProtocolCapability::MAV_PROTOCOL_CAPABILITY_SET_ATTITUDE_TARGET
            | MavProtocolCapability::MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_LOCAL_NED
            | MavProtocolCapability::MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_GLOBAL_INT,
        uid: 0x7274_666c_0000_0000 | u64::from(system_id),
        // major.minor.patch, release type FF (PX4's encoding).
        flight_sw_version: (major << 24) | (minor << 16) | (patch << 8) | 0xFF,
        middleware_sw_version: 0,
        os_sw_version: 0,
        board_version: 0,
        vendor_id: 0,
        product_id: 0,
        flight_custom_version: [0; 8],
        middleware_custom_version: [0; 8],
        os_custom_version: [0; 8],
        uid2: [0; 18],
    })
}

fn protocol_version() -> MavMessage {
    MavMessage::PROTOCOL_VERSION(PROTOCOL_VERSION_DATA {
        version: 200,
        min_version: 200,
        max_version: 200,
        spec_version_hash: [0; 8],
        library_version_hash: [0; 8],
    })
}

/// The target system and component a message names, if it names them.
fn target_of(message: &MavMessage) -> Option<(u8, u8)> {
    Some(match message {
        MavMessage::COMMAND_LONG(m) => (m.target_system, m.target_component),
        MavMessage::COMMAND_INT(m) => (m.target_system, m.target_component),
        MavMessage::PARAM_SET(m) => (m.target_system, m.target_component),
        MavMessage::PARAM_REQUEST_READ(m) => (m.target_system, m.target_component),
        MavMessage::PARAM_REQUEST_LIST(m) => (m.target_system, m.target_component),
        MavMessage::MISSION_COUNT(m) => (m.target_system, m.target_component),
        MavMessage::MISSION_ITEM_INT(m) => (m.target_system, m.target_component),
        MavMessage::MISSION_REQUEST_LIST(m) => (m.target_system, m.target_component),
        MavMessage::MISSION_REQUEST_INT(m) => (m.target_system, m.target_component),
        MavMessage::MISSION_REQUEST(m) => (m.target_system, m.target_component),
        MavMessage::MISSION_ACK(m) => (m.target_system, m.target_component),
        MavMessage::MISSION_CLEAR_ALL(m) => (m.target_system, m.target_component),
        MavMessage::MISSION_SET_CURRENT(m) => (m.target_system, m.target_component),
        _ => return None,
    })
}

impl Core {
    /// A core for system `system_id` with `links` links; commands that change the vehicle
    /// are accepted from `accept` only (empty: from anyone).
    pub fn new(system_id: u8, links: usize, accept: Vec<u8>, params: Params, store: Store) -> Self {
        let offboard_limits = params.offboard_limits();
        Self {
            system_id,
            accept,
            streams: (0..links).map(|_| Streams::new()).collect(),
            missions: (0..links).map(|_| MissionProtocol::new()).collect(),
            store,
            dedup: Dedup::new(),
            queue: VecDeque::new(),
            in_flight: None,
            last_sequence: 0,
            params,
            pending_param: None,
            revision: 0,
            last_status: None,
            restarts: [0; Role::COUNT],
            given_up: [false; Role::COUNT],
            statustext_id: 0,
            counters: Counters::default(),
            offboard_limits,
            offboard_sequence: 0,
            offboard_warned_ns: vec![None; links],
        }
    }

    /// Takes over a tuning already flying (a restarted endpoint), so that reads show it and
    /// new changes build on it.
    pub fn adopt_tuning(&mut self, tuning: &Tuning) {
        self.params.adopt(tuning);
        self.revision = self.revision.max(tuning.revision);
    }

    /// Queues STATUSTEXT `text` (chunked when long) to `to`.
    fn say(&mut self, fx: &mut Effects, to: To, (severity, text): (MavSeverity, &str)) {
        self.statustext_id = self.statustext_id.wrapping_add(1).max(1);
        for m in statustexts(severity, text, self.statustext_id) {
            fx.send.push((to, m));
        }
    }

    fn allowed(&self, system: u8) -> bool {
        self.accept.is_empty() || self.accept.contains(&system)
    }

    /// Handles one message received on `link`.
    pub fn handle(
        &mut self,
        now_ns: u64,
        link: usize,
        header: &MavHeader,
        message: &MavMessage,
        view: &VehicleView,
        fx: &mut Effects,
    ) {
        let from = Peer {
            system: header.system_id as u8,
            component: header.component_id,
        };
        if let Some((system, component)) = target_of(message)
            && (system != 0 && system != self.system_id
                || component != 0 && component != COMPONENT_ID)
        {
            self.counters.not_for_us += 1;
            return;
        }
        match message {
            MavMessage::COMMAND_LONG(c) => {
                let p = CommandParams {
                    command: c.command,
                    p: [c.param1, c.param2, c.param3, c.param4],
                    x: f64::from(c.param5),
                    y: f64::from(c.param6),
                    z: c.param7,
                    frame: None,
                };
                self.command(now_ns, link, from, &p, c.confirmation, view, fx);
            }
            MavMessage::COMMAND_INT(c) => {
                let p = CommandParams {
                    command: c.command,
                    p: [c.param1, c.param2, c.param3, c.param4],
                    x: f64::from(c.x) * 1e-7,
                    y: f64::from(c.y) * 1e-7,
                    z: c.z,
                    frame: Some(c.frame),
                };
                self.command(now_ns, link, from, &p, 0, view, fx);
            }
            MavMessage::PARAM_REQUEST_LIST(_) => {
                for i in 0..self.params.count() {
                    if let Some(m) = self.params.value_message(i) {
                        fx.send.push((To::Link(link), m));
                    }
                }
            }
            MavMessage::PARAM_REQUEST_READ(r) => {
                let index = if r.param_index >= 0 {
                    Some(r.param_index as usize)
                } else {
                    self.params.index_of(&params::name_of(&r.param_id[..]))
                };
                if let Some(m) = index.and_then(|i| self.params.value_message(i)) {
                    fx.send.push((To::Link(link), m));
                }
            }
            MavMessage::PARAM_SET(s) => self.param_set(now_ns, link, from, s, fx),
            MavMessage::SET_POSITION_TARGET_LOCAL_NED(_)
            | MavMessage::SET_POSITION_TARGET_GLOBAL_INT(_)
            | MavMessage::SET_ATTITUDE_TARGET(_) => {
                self.offboard(now_ns, link, from, message, view, fx);
            }
            MavMessage::MISSION_COUNT(_)
            | MavMessage::MISSION_CLEAR_ALL(_)
            | MavMessage::MISSION_ITEM_INT(_)
                if !self.allowed(from.system) =>
            {
                self.counters.refused_senders += 1;
                let mission_type = match message {
                    MavMessage::MISSION_COUNT(m) => m.mission_type,
                    MavMessage::MISSION_CLEAR_ALL(m) => m.mission_type,
                    MavMessage::MISSION_ITEM_INT(m) => m.mission_type,
                    _ => mavlink::dialects::common::MavMissionType::MAV_MISSION_TYPE_MISSION,
                };
                fx.send.push((
                    To::Link(link),
                    rtflight_link::gcs::mission::ack(
                        from,
                        MavMissionResult::MAV_MISSION_DENIED,
                        mission_type,
                        0,
                    ),
                ));
                self.say(
                    fx,
                    To::Link(link),
                    (
                        MavSeverity::MAV_SEVERITY_WARNING,
                        &format!(
                            "Mission upload refused: system {} not accepted",
                            from.system
                        ),
                    ),
                );
            }
            MavMessage::MISSION_COUNT(_)
            | MavMessage::MISSION_ITEM_INT(_)
            | MavMessage::MISSION_REQUEST_LIST(_)
            | MavMessage::MISSION_REQUEST_INT(_)
            | MavMessage::MISSION_REQUEST(_)
            | MavMessage::MISSION_ACK(_)
            | MavMessage::MISSION_CLEAR_ALL(_) => {
                let Some(protocol) = self.missions.get_mut(link) else {
                    return;
                };
                let mut out = Vec::new();
                let upload = protocol.on_message(now_ns, from, message, &self.store, &mut out);
                fx.send.extend(out.into_iter().map(|m| (To::Link(link), m)));
                if let Some(upload) = upload {
                    self.finish_upload(link, upload, view, fx);
                }
            }
            MavMessage::MISSION_SET_CURRENT(s) if self.allowed(from.system) => {
                let operator = OperatorCommand {
                    immediate: true,
                    set_current: i32::from(s.seq),
                    ..OperatorCommand::NONE
                };
                self.enqueue(
                    link,
                    from,
                    MavCmd::MAV_CMD_DO_SET_MISSION_CURRENT,
                    CommandKey::new(
                        (from.system, from.component),
                        &CommandParams {
                            command: MavCmd::MAV_CMD_DO_SET_MISSION_CURRENT,
                            p: [f32::from(s.seq), 0.0, 0.0, 0.0],
                            x: 0.0,
                            y: 0.0,
                            z: 0.0,
                            frame: None,
                        },
                    ),
                    operator,
                    // The legacy message has no ACK: MISSION_CURRENT tells.
                    false,
                );
            }
            _ => {}
        }
    }

    /// An offboard setpoint (PX4 `mavlink_receiver`): from an accepted sender, in a frame the
    /// vehicle takes and within the loops' limits, it is published with the next sequence
    /// (its proof of life, in any mode; the commander decides whether it is flown). A
    /// refusal is counted and said, at most once a second per link.
    fn offboard(
        &mut self,
        now_ns: u64,
        link: usize,
        from: Peer,
        message: &MavMessage,
        view: &VehicleView,
        fx: &mut Effects,
    ) {
        let frame = VehicleFrame::new(
            view.local.as_ref(),
            view.attitude,
            view.status.as_ref().map(|s| &s.home),
        );
        let decoded = match message {
            MavMessage::SET_POSITION_TARGET_LOCAL_NED(m) => offboard::from_local_ned(m, &frame),
            MavMessage::SET_POSITION_TARGET_GLOBAL_INT(m) => offboard::from_global_int(m, &frame),
            MavMessage::SET_ATTITUDE_TARGET(m) => Ok(offboard::from_attitude_target(m)),
            _ => return,
        };
        let verdict = if self.allowed(from.system) {
            decoded.and_then(|sp| sp.check(&self.offboard_limits).map(|()| sp))
        } else {
            Err(OffboardRefusal::Unsupported(
                "setpoints from a system not accepted",
            ))
        };
        match verdict {
            Ok(sp) => {
                self.counters.offboard_accepted += 1;
                self.offboard_sequence = self.offboard_sequence.wrapping_add(1);
                fx.offboard = Some(OffboardSetpoint {
                    sequence: self.offboard_sequence,
                    ..sp
                });
            }
            Err(why) => {
                self.counters.offboard_refused += 1;
                let due = self
                    .offboard_warned_ns
                    .get(link)
                    .copied()
                    .flatten()
                    .is_none_or(|t| now_ns.saturating_sub(t) >= OFFBOARD_WARNING_INTERVAL_NS);
                if due {
                    if let Some(w) = self.offboard_warned_ns.get_mut(link) {
                        *w = Some(now_ns);
                    }
                    let name = match message {
                        MavMessage::SET_POSITION_TARGET_LOCAL_NED(_) => {
                            "SET_POSITION_TARGET_LOCAL_NED"
                        }
                        MavMessage::SET_POSITION_TARGET_GLOBAL_INT(_) => {
                            "SET_POSITION_TARGET_GLOBAL_INT"
                        }
                        _ => "SET_ATTITUDE_TARGET",
                    };
                    self.say(
                        fx,
                        To::Link(link),
                        (
                            MavSeverity::MAV_SEVERITY_WARNING,
                            &format!("Offboard: {name} refused: {why}"),
                        ),
                    );
                }
            }
        }
    }

    #[allow(
        clippy::too_many_arguments,
        reason = "a command's sender, link, parameters and confirmation arrive together and are all needed to answer it"
    )]
    fn command(
        &mut self,
        now_ns: u64,
        link: usize,
        from: Peer,
        p: &CommandParams,
        confirmation: u8,
        view: &VehicleView,
        fx: &mut Effects,
    ) {
        self.counters.commands += 1;
        let key = CommandKey::new((from.system, from.component), p);
        match self.dedup.check(key, confirmation, now_ns) {
            Seen::New => {}
            Seen::InProgress => {
                self.counters.retries += 1;
                return;
            }
            Seen::Answered(result) => {
                self.counters.retries += 1;
                fx.send.push((To::Link(link), ack(p.command, result, from)));
                return;
            }
        }
        let home_alt = view
            .status
            .filter(|s| s.home.valid)
            .map(|s| s.home.alt)
            .or_else(|| view.local.map(|l| l.ref_alt).filter(|a| a.is_finite()));
        let request = commands::decode(p, home_alt);
        if commands::commands_the_vehicle(&request) && !self.allowed(from.system) {
            self.counters.refused_senders += 1;
            self.answer(link, from, p.command, key, MavResult::MAV_RESULT_DENIED, fx);
            self.say(
                fx,
                To::Link(link),
                (
                    MavSeverity::MAV_SEVERITY_WARNING,
                    &format!(
                        "Command refused: system {} is not an accepted GCS",
                        from.system
                    ),
                ),
            );
            return;
        }
        match request {
            Request::Operator(mut operator) => {
                // A takeoff without an altitude above home (none, or an AMSL one below home,
                // as PX4's Takeoff judges it) climbs to MIS_TAKEOFF_ALT as the operator last
                // set it.
                if operator.takeoff
                    && !(operator.takeoff_altitude.is_finite() && operator.takeoff_altitude > 0.0)
                {
                    operator.takeoff_altitude = self.params.config().commander.MIS_TAKEOFF_ALT;
                }
                self.enqueue(link, from, p.command, key, operator, true);
                self.pump(now_ns, view, fx);
            }
            Request::SendMessage(id) => {
                let message = match id {
                    telemetry::id::AUTOPILOT_VERSION => Some(autopilot_version(self.system_id)),
                    telemetry::id::PROTOCOL_VERSION => Some(protocol_version()),
                    other => telemetry::build(other, view, 0, 0),
                };
                match message {
                    Some(m) => {
                        self.answer(
                            link,
                            from,
                            p.command,
                            key,
                            MavResult::MAV_RESULT_ACCEPTED,
                            fx,
                        );
                        fx.send.push((To::Link(link), m));
                    }
                    None => {
                        // A message we send, with no data yet (home before a position fix):
                        // try again later; any other: not ours.
                        let known = telemetry::DEFAULT_STREAMS.iter().any(|(m, _)| *m == id);
                        let result = if known {
                            MavResult::MAV_RESULT_TEMPORARILY_REJECTED
                        } else {
                            MavResult::MAV_RESULT_UNSUPPORTED
                        };
                        self.answer(link, from, p.command, key, result, fx);
                    }
                }
            }
            Request::InjectFailure(sensor, failure, instance) => {
                // PX4's gate: failure injection only once a ground station has enabled it.
                let (result, text) = if self.params.config().gcs.SYS_FAILURE_EN {
                    fx.sensor_fault = Some((sensor, instance, failure));
                    let which = match instance {
                        0 => String::new(),
                        n => format!(" {n}"),
                    };
                    (
                        MavResult::MAV_RESULT_ACCEPTED,
                        (
                            MavSeverity::MAV_SEVERITY_WARNING,
                            format!("Failure injected: {sensor}{which} {failure}"),
                        ),
                    )
                } else {
                    (
                        MavResult::MAV_RESULT_DENIED,
                        (
                            MavSeverity::MAV_SEVERITY_WARNING,
                            "Failure injection refused: SYS_FAILURE_EN is 0".to_owned(),
                        ),
                    )
                };
                self.answer(link, from, p.command, key, result, fx);
                self.say(fx, To::Link(link), (text.0, &text.1));
            }
            Request::SetInterval(id, us) => {
                let ok = self
                    .streams
                    .get_mut(link)
                    .is_some_and(|s| s.set_interval(id, us));
                let result = if ok {
                    MavResult::MAV_RESULT_ACCEPTED
                } else {
                    MavResult::MAV_RESULT_UNSUPPORTED
                };
                self.answer(link, from, p.command, key, result, fx);
            }
            Request::InvalidParam(n) => {
                self.answer(link, from, p.command, key, MavResult::MAV_RESULT_DENIED, fx);
                let value = match n {
                    1..=4 => f64::from(p.p[usize::from(n) - 1]),
                    5 => p.x,
                    6 => p.y,
                    _ => f64::from(p.z),
                };
                self.say(
                    fx,
                    To::Link(link),
                    (
                        MavSeverity::MAV_SEVERITY_WARNING,
                        &format!("Command refused: param{n} = {value} is not valid"),
                    ),
                );
            }
            Request::UnknownMode => {
                self.answer(link, from, p.command, key, MavResult::MAV_RESULT_DENIED, fx);
                self.say(
                    fx,
                    To::Link(link),
                    (MavSeverity::MAV_SEVERITY_WARNING, "Mode not available"),
                );
            }
            Request::Unsupported => {
                self.answer(
                    link,
                    from,
                    p.command,
                    key,
                    MavResult::MAV_RESULT_UNSUPPORTED,
                    fx,
                );
            }
        }
    }

    fn answer(
        &mut self,
        link: usize,
        peer: Peer,
        command: MavCmd,
        key: CommandKey,
        result: MavResult,
        fx: &mut Effects,
    ) {
        self.dedup.answered(key, result);
        fx.send.push((To::Link(link), ack(command, result, peer)));
    }

    fn enqueue(
        &mut self,
        link: usize,
        peer: Peer,
        command: MavCmd,
        key: CommandKey,
        operator: OperatorCommand,
        acked: bool,
    ) {
        if self.queue.len() >= 16 {
            return;
        }
        self.queue.push_back(Queued {
            link,
            peer,
            command,
            key,
            operator,
            acked,
        });
    }

    /// Publishes the next queued command once the previous one is answered (the command
    /// topic holds one value: two commands in one commander step would lose one).
    fn pump(&mut self, now_ns: u64, view: &VehicleView, fx: &mut Effects) {
        if let (Some(f), Some(s)) = (self.in_flight, view.status)
            && s.command.sequence == f.sequence
            && s.command.result != CommandResult::Pending
        {
            let result = result_of(s.command.result);
            if f.queued.acked {
                self.answer(
                    f.queued.link,
                    f.queued.peer,
                    f.queued.command,
                    f.queued.key,
                    result,
                    fx,
                );
            }
            if s.command.result != CommandResult::Accepted {
                let what = match f.queued.command {
                    MavCmd::MAV_CMD_COMPONENT_ARM_DISARM if f.queued.operator.arm => "Arming",
                    MavCmd::MAV_CMD_COMPONENT_ARM_DISARM => "Disarming",
                    MavCmd::MAV_CMD_NAV_TAKEOFF => "Takeoff",
                    MavCmd::MAV_CMD_NAV_LAND => "Landing",
                    MavCmd::MAV_CMD_NAV_RETURN_TO_LAUNCH => "Return",
                    MavCmd::MAV_CMD_DO_SET_MODE => "Mode change",
                    MavCmd::MAV_CMD_DO_REPOSITION | MavCmd::MAV_CMD_NAV_LOITER_UNLIM => {
                        "Reposition"
                    }
                    MavCmd::MAV_CMD_DO_CHANGE_SPEED => "Speed change",
                    MavCmd::MAV_CMD_DO_PAUSE_CONTINUE => "Pause/continue",
                    _ => "Command",
                };
                self.say(
                    fx,
                    To::All,
                    (
                        MavSeverity::MAV_SEVERITY_WARNING,
                        &format!("{what} refused: {}", s.command.result.reason()),
                    ),
                );
            }
            self.in_flight = None;
        }
        if let Some(f) = self.in_flight
            && now_ns.saturating_sub(f.sent_ns) > COMMAND_TIMEOUT_NS
            && f.queued.acked
        {
            self.answer(
                f.queued.link,
                f.queued.peer,
                f.queued.command,
                f.queued.key,
                MavResult::MAV_RESULT_FAILED,
                fx,
            );
            self.say(
                fx,
                To::All,
                (
                    MavSeverity::MAV_SEVERITY_ERROR,
                    "Command failed: the commander did not answer",
                ),
            );
            self.in_flight = None;
        }
        if self.in_flight.is_none()
            && let Some(q) = self.queue.pop_front()
        {
            let seen = view.status.map_or(0, |s| s.command.sequence);
            let sequence = self.last_sequence.max(seen) + 1;
            self.last_sequence = sequence;
            let mut operator = q.operator;
            operator.sequence = sequence;
            fx.command = Some(operator);
            self.in_flight = Some(InFlight {
                queued: q,
                sequence,
                sent_ns: now_ns,
            });
        }
    }

    fn finish_upload(&mut self, link: usize, upload: Upload, view: &VehicleView, fx: &mut Effects) {
        let mut texts: Vec<(MavSeverity, String)> = Vec::new();
        let result = match upload {
            Upload::Clear(plans) => self.clear_plans(plans, view, fx, &mut texts),
            Upload::Replace(Plan::Mission, items) => {
                self.replace_mission(items, view, fx, &mut texts)
            }
            Upload::Replace(plan, items) => self.replace_fence(plan, items, view, fx, &mut texts),
        };
        let mut out = Vec::new();
        if let Some(p) = self.missions.get_mut(link) {
            match result {
                Ok(id) => p.finish_upload(MavMissionResult::MAV_MISSION_ACCEPTED, id, &mut out),
                Err((code, id)) => p.finish_upload(code, id, &mut out),
            }
        }
        fx.send.extend(out.into_iter().map(|m| (To::Link(link), m)));
        // Said after the ACK: a GCS waiting for the ACK drops what comes first.
        for (severity, text) in texts {
            self.say(fx, To::Link(link), (severity, &text));
        }
    }

    /// The bounds an upload is checked against: the fence and GF_* about home (or, before
    /// home is set, the local origin). Before either (the EKF has not yet fused GPS) the
    /// fence's regions and GF_MAX_VER_DIST are still checked, as PX4's MissionFeasibility
    /// checks a polygon without home; the distance from home is not, and the commander
    /// checks every bound again when the mission starts.
    fn bounds<'a>(
        &self,
        fence: &'a Geofence,
        params: &'a rtflight_laws::mission::geofence::GeofenceParams,
        view: &VehicleView,
    ) -> FenceBounds<'a> {
        let home = match view.status.filter(|s| s.home.valid) {
            Some(s) => GeoPoint::new(s.home.lat, s.home.lon),
            None => view
                .local
                .map(|l| GeoPoint::new(l.ref_lat, l.ref_lon))
                .filter(|h| h.lat.is_finite() && h.lon.is_finite())
                .unwrap_or(GeoPoint::new(f64::NAN, f64::NAN)),
        };
        FenceBounds {
            fence,
            params,
            home,
        }
    }

    /// MISSION_CLEAR_ALL (or a count of 0): the plans named, except a mission being flown.
    fn clear_plans(
        &mut self,
        plans: &[Plan],
        view: &VehicleView,
        fx: &mut Effects,
        texts: &mut Vec<(MavSeverity, String)>,
    ) -> Result<u32, (MavMissionResult, u32)> {
        let flying_mission = view
            .status
            .is_some_and(|s| s.armed && s.mode == FlightMode::Mission);
        if plans.contains(&Plan::Mission) {
            if flying_mission {
                texts.push((
                    MavSeverity::MAV_SEVERITY_WARNING,
                    "Mission not cleared: it is being flown (hold or land first)".to_owned(),
                ));
                return Err((MavMissionResult::MAV_MISSION_DENIED, self.store.id));
            }
            self.store.id += 1;
            self.store.items.clear();
            self.store.mission = None;
            self.store.current = 0;
            fx.cleared = Some(self.store.id);
        }
        let fence = plans.contains(&Plan::Fence);
        let rally = plans.contains(&Plan::Rally);
        if fence || rally {
            if fence {
                self.store.fence = Geofence::EMPTY;
                self.store.fence_items.clear();
            }
            if rally {
                self.store.rally = RallyPoints::EMPTY;
                self.store.rally_items.clear();
            }
            self.store.fence_id += 1;
            fx.fence = Some(self.store.fence_update());
        }
        Ok(match plans {
            [Plan::Fence] | [Plan::Rally] => self.store.fence_id,
            _ => self.store.id,
        })
    }

    /// A mission upload: validated as the stack flies it, then against the fence (PX4's
    /// feasibility check: every item with a position inside it, named if not).
    fn replace_mission(
        &mut self,
        items: Vec<RawItem>,
        view: &VehicleView,
        fx: &mut Effects,
        texts: &mut Vec<(MavSeverity, String)>,
    ) -> Result<u32, (MavMissionResult, u32)> {
        let home_alt = view
            .status
            .filter(|s| s.home.valid)
            .map(|s| s.home.alt)
            .or_else(|| view.local.map(|l| l.ref_alt).filter(|a| a.is_finite()));
        let refused = |text: String, code: u8, texts: &mut Vec<(MavSeverity, String)>, id| {
            texts.push((MavSeverity::MAV_SEVERITY_WARNING, text));
            let code = num_traits::FromPrimitive::from_u8(code)
                .unwrap_or(MavMissionResult::MAV_MISSION_ERROR);
            Err((code, id))
        };
        let mission = match mission_from_raw(&items, home_alt) {
            Ok(mission) => mission,
            Err(e) => {
                return refused(
                    format!("Mission refused: {e}"),
                    e.mav_mission_result(),
                    texts,
                    self.store.id,
                );
            }
        };
        let params = self.params.geofence();
        let fence = self.store.fence;
        if let Some(v) = mission_violation(&self.bounds(&fence, &params, view), &mission) {
            // The position's field: x/y (param 5) for the fence and the distance, z (7) for
            // the altitude.
            let code = if v.breach.fence || v.breach.distance_to_home {
                10
            } else {
                12
            };
            return refused(format!("Mission refused: {v}"), code, texts, self.store.id);
        }
        let payload = items.iter().filter(|i| is_payload(i.command)).count();
        if payload > 0 {
            // As PX4 without a camera: said once, the items kept as uploaded.
            texts.push((
                MavSeverity::MAV_SEVERITY_INFO,
                format!(
                    "Mission: {payload} camera/gimbal item(s) stored but not acted on: this vehicle has no payload"
                ),
            ));
        }
        let id = self.store.id + 1;
        fx.mission = Some((id, mission, items.clone()));
        self.store.items = items;
        self.store.id = id;
        self.store.current = 0;
        self.store.mission = Some(mission);
        Ok(id)
    }

    /// A fence or rally upload: converted and checked item by item; a fence the stored
    /// mission leaves is accepted and said (the mission will not start: the commander checks
    /// again at the start).
    fn replace_fence(
        &mut self,
        plan: Plan,
        items: Vec<RawItem>,
        view: &VehicleView,
        fx: &mut Effects,
        texts: &mut Vec<(MavSeverity, String)>,
    ) -> Result<u32, (MavMissionResult, u32)> {
        let what = if plan == Plan::Fence {
            "Geofence"
        } else {
            "Rally points"
        };
        let converted = match plan {
            Plan::Fence => fence_from_raw(&items).map(|f| (f, self.store.rally)),
            _ => rally_from_raw(&items).map(|r| (self.store.fence, r)),
        };
        let (fence, rally) = match converted {
            Ok(c) => c,
            Err(e) => {
                texts.push((
                    MavSeverity::MAV_SEVERITY_WARNING,
                    format!("{what} refused: {e}"),
                ));
                let code = num_traits::FromPrimitive::from_u8(e.mav_mission_result())
                    .unwrap_or(MavMissionResult::MAV_MISSION_ERROR);
                return Err((code, self.store.fence_id));
            }
        };
        if plan == Plan::Fence {
            let params = self.params.geofence();
            if let Some(v) = self
                .store
                .mission
                .as_ref()
                .and_then(|m| mission_violation(&self.bounds(&fence, &params, view), m))
            {
                texts.push((
                    MavSeverity::MAV_SEVERITY_WARNING,
                    format!("Geofence: mission {v}"),
                ));
            }
            self.store.fence = fence;
            self.store.fence_items = items;
        } else {
            self.store.rally = rally;
            self.store.rally_items = items;
        }
        self.store.fence_id += 1;
        fx.fence = Some(self.store.fence_update());
        Ok(self.store.fence_id)
    }

    fn param_set(
        &mut self,
        now_ns: u64,
        link: usize,
        from: Peer,
        s: &mavlink::dialects::common::PARAM_SET_DATA,
        fx: &mut Effects,
    ) {
        let name = params::name_of(&s.param_id[..]);
        let index = self.params.index_of(&name);
        let echo = |p: &Params, fx: &mut Effects| {
            if let Some(m) = index.and_then(|i| p.value_message(i)) {
                fx.send.push((To::Link(link), m));
            }
        };
        let value = params::decode(s.param_value, s.param_type);
        let refusal = if !self.allowed(from.system) {
            self.counters.refused_senders += 1;
            Some(format!(
                "{name} not set: system {} is not an accepted GCS",
                from.system
            ))
        } else if self.pending_param.is_some() {
            Some(format!("{name} not set: busy with another change"))
        } else if value.is_none() {
            Some(format!("{name}: unknown type"))
        } else {
            None
        };
        let (Some(value), None) = (value, &refusal) else {
            let why = refusal.unwrap_or_default();
            self.say(
                fx,
                To::Link(link),
                (MavSeverity::MAV_SEVERITY_WARNING, &why),
            );
            echo(&self.params, fx);
            return;
        };
        match self.params.set(&name, value, self.revision + 1) {
            SetOutcome::Live(tuning) => {
                self.revision = tuning.revision;
                // MPC_XY_VEL_MAX bounds offboard setpoints too.
                self.offboard_limits = self.params.offboard_limits();
                fx.tuning = Some(tuning);
                if let Some(i) = index {
                    self.pending_param = Some(PendingParam {
                        index: i,
                        revision: tuning.revision,
                        since_ns: now_ns,
                    });
                }
            }
            SetOutcome::Unchanged | SetOutcome::Applied => echo(&self.params, fx),
            SetOutcome::Refused(why) => {
                self.say(
                    fx,
                    To::Link(link),
                    (MavSeverity::MAV_SEVERITY_WARNING, &why),
                );
                echo(&self.params, fx);
            }
        }
    }

    /// The passing of time: telemetry due on each link, mission retries, command outcomes,
    /// parameter confirmations and events (STATUSTEXT, MISSION_ITEM_REACHED).
    #[allow(
        clippy::too_many_arguments,
        reason = "the clock, the vehicle view and the stack's state are what every stream reads; grouping them would only rename them"
    )]
    pub fn tick(
        &mut self,
        now_ns: u64,
        time_boot_ms: u32,
        view: &VehicleView,
        applied: (u32, u32),
        supervision: Option<([u32; Role::COUNT], [bool; Role::COUNT])>,
        drop_rate: u16,
        fx: &mut Effects,
    ) {
        self.pump(now_ns, view, fx);
        let mut due = Vec::new();
        for (link, streams) in self.streams.iter_mut().enumerate() {
            due.clear();
            streams.due(now_ns, &mut due);
            for id in &due {
                if let Some(m) = telemetry::build(*id, view, time_boot_ms, drop_rate) {
                    fx.send.push((To::Link(link), m));
                }
            }
        }
        for (link, p) in self.missions.iter_mut().enumerate() {
            let mut out = Vec::new();
            p.tick(now_ns, &mut out);
            fx.send.extend(out.into_iter().map(|m| (To::Link(link), m)));
        }
        if let Some(pending) = self.pending_param.clone() {
            let confirmed = applied.0 >= pending.revision && applied.1 >= pending.revision;
            if confirmed || now_ns.saturating_sub(pending.since_ns) > PARAM_TIMEOUT_NS {
                if !confirmed {
                    self.say(
                        fx,
                        To::All,
                        (
                            MavSeverity::MAV_SEVERITY_WARNING,
                            "Parameter change not confirmed by the stages yet",
                        ),
                    );
                }
                if let Some(m) = self.params.value_message(pending.index) {
                    fx.send.push((To::All, m));
                }
                self.pending_param = None;
            }
        }
        self.events(view, supervision, fx);
    }

    fn events(
        &mut self,
        view: &VehicleView,
        supervision: Option<([u32; Role::COUNT], [bool; Role::COUNT])>,
        fx: &mut Effects,
    ) {
        if let Some(s) = view.status {
            if let Some(last) = self.last_status {
                // The completions since the last status are the items up to the last one
                // completed, in order (the navigator stops an update at a jump).
                if s.mission.reached > last.mission.reached
                    && s.mission_id == last.mission_id
                    && s.mission.last_reached != NONE_REACHED
                {
                    let n = s.mission.reached - last.mission.reached;
                    let first = s.mission.last_reached.saturating_sub(n - 1);
                    for seq in first..=s.mission.last_reached {
                        fx.send.push((
                            To::All,
                            MavMessage::MISSION_ITEM_REACHED(MISSION_ITEM_REACHED_DATA { seq }),
                        ));
                    }
                }
                if s.mission.current != last.mission.current
                    && let Some(m) = telemetry::build(telemetry::id::MISSION_CURRENT, view, 0, 0)
                {
                    fx.send.push((To::All, m));
                }
                if s.home.valid
                    && !last.home.valid
                    && let Some(m) = telemetry::build(telemetry::id::HOME_POSITION, view, 0, 0)
                {
                    fx.send.push((To::All, m));
                }
                if s.geofence.any() && !last.geofence.any() {
                    // PX4: "Geofence violated" and the action (mavlink_log_critical).
                    let action = self.params.geofence().action;
                    self.say(
                        fx,
                        To::All,
                        (
                            MavSeverity::MAV_SEVERITY_CRITICAL,
                            &format!(
                                "Geofence breach: {} (GF_ACTION {})",
                                s.geofence,
                                action.name()
                            ),
                        ),
                    );
                } else if s.mode != last.mode && s.failsafe && !last.failsafe {
                    self.say(
                        fx,
                        To::All,
                        (
                            MavSeverity::MAV_SEVERITY_CRITICAL,
                            &format!(
                                "Failsafe: {} (position estimate lost or stack not whole)",
                                s.mode.name()
                            ),
                        ),
                    );
                }
                if s.armed != last.armed {
                    let text = if s.armed { "Armed" } else { "Disarmed" };
                    self.say(fx, To::All, (MavSeverity::MAV_SEVERITY_INFO, text));
                    // The armed state changes on the wire now, not at the next 1 Hz beat.
                    fx.send.push((To::All, telemetry::heartbeat(view)));
                }
            }
            self.store.current = s.mission.current;
            self.last_status = Some(s);
        }
        if let Some((restarts, given_up)) = supervision {
            for role in Role::ALL {
                let i = role as usize;
                if restarts[i] > self.restarts[i] {
                    self.say(
                        fx,
                        To::All,
                        (
                            MavSeverity::MAV_SEVERITY_WARNING,
                            &format!("rtflight-{} restarted ({})", role.name(), restarts[i]),
                        ),
                    );
                }
                if given_up[i] && !self.given_up[i] {
                    self.say(
                        fx,
                        To::All,
                        (
                            MavSeverity::MAV_SEVERITY_CRITICAL,
                            &format!("rtflight-{} given up: the vehicle lands", role.name()),
                        ),
                    );
                }
            }
            self.restarts = restarts;
            self.given_up = given_up;
        }
    }
}

/// The items a download returns for a fence that came from a file.
pub fn fence_items_of(fence: &Geofence) -> Vec<RawItem> {
    let mut out = [RawItem::default(); rtflight_laws::mission::geofence::MAX_FENCE_ITEMS];
    let n = rtflight_laws::mission::fence_items::raw_from_fence(fence, &mut out);
    out[..n].to_vec()
}

/// The items a download returns for rally points that came from a file.
pub fn rally_items_of(rally: &RallyPoints) -> Vec<RawItem> {
    let mut out = [RawItem::default(); rtflight_laws::mission::geofence::MAX_RALLY_POINTS];
    let n = rtflight_laws::mission::fence_items::raw_from_rally(rally, &mut out);
    out[..n].to_vec()
}

/// The items a download returns for a mission that came from a file (no items uploaded).
pub fn items_of(mission: &Mission, home_lat: f64, home_lon: f64) -> Vec<RawItem> {
    let mut out = [RawItem::default(); MAX_MISSION_ITEMS];
    let n = rtflight_laws::mission::mavlink_items::raw_from_mission(
        mission, home_lat, home_lon, &mut out,
    );
    out[..n].to_vec()
}

#[cfg(test)]
mod tests {
    use super::*;
    use mavlink::dialects::common::{COMMAND_LONG_DATA, MISSION_COUNT_DATA, MavMissionType};
    use mavlink::{MavlinkVersion, Message};
    use rtflight_laws::stages::{CommandOutcome, HomePosition};

    fn core() -> Core {
        let config = rtflight_config::Config::embedded_default().unwrap();
        Core::new(1, 2, vec![245, 255], Params::new(config), Store::default())
    }

    fn header(system: u8) -> MavHeader {
        MavHeader {
            system_id: u32::from(system),
            component_id: 190,
            sequence: 0,
        }
    }

    fn long(command: MavCmd, p1: f32, confirmation: u8, target: u8) -> MavMessage {
        MavMessage::COMMAND_LONG(COMMAND_LONG_DATA {
            param1: p1,
            param2: 0.0,
            param3: 0.0,
            param4: 0.0,
            param5: 0.0,
            param6: 0.0,
            param7: 0.0,
            command,
            target_system: target,
            target_component: 1,
            confirmation,
        })
    }

    /// The STATUSTEXT chunks sent.
    fn texts(fx: &Effects) -> Vec<String> {
        fx.send
            .iter()
            .filter_map(|(_, m)| match m {
                MavMessage::STATUSTEXT(t) => t.text.to_str().ok().map(str::to_owned),
                _ => None,
            })
            .collect()
    }

    fn acks(fx: &Effects) -> Vec<(MavCmd, MavResult, u8, u8)> {
        fx.send
            .iter()
            .filter_map(|(_, m)| match m {
                MavMessage::COMMAND_ACK(a) => {
                    Some((a.command, a.result, a.target_system, a.target_component))
                }
                _ => None,
            })
            .collect()
    }

    fn status_with(outcome: CommandOutcome) -> VehicleView {
        VehicleView {
            status: Some(VehicleStatus {
                command: outcome,
                home: HomePosition {
                    valid: true,
                    alt: 488.0,
                    ..HomePosition::default()
                },
                ..VehicleStatus::default()
            }),
            ..VehicleView::default()
        }
    }

    #[test]
    fn an_arm_goes_to_the_commander_and_its_outcome_is_the_one_ack() {
        let mut c = core();
        c.last_sequence = 41;
        let mut fx = Effects::default();
        let view = VehicleView::default();
        let arm = long(MavCmd::MAV_CMD_COMPONENT_ARM_DISARM, 1.0, 0, 1);
        c.handle(0, 0, &header(245), &arm, &view, &mut fx);
        let sent = fx.command.take().expect("no operator command");
        assert!(sent.arm && sent.immediate);
        assert_eq!(
            sent.sequence, 42,
            "sequence continues above the last one seen"
        );
        assert!(acks(&fx).is_empty(), "acked before the commander answered");
        // A retry while in progress says nothing and is not sent again.
        fx.send.clear();
        c.handle(
            1,
            0,
            &header(245),
            &long(MavCmd::MAV_CMD_COMPONENT_ARM_DISARM, 1.0, 1, 1),
            &view,
            &mut fx,
        );
        assert!(fx.command.is_none() && acks(&fx).is_empty());
        let done = status_with(CommandOutcome {
            sequence: 42,
            result: CommandResult::NotSettled,
        });
        c.tick(2, 0, &done, (0, 0), None, 0, &mut fx);
        assert_eq!(
            acks(&fx),
            vec![(
                MavCmd::MAV_CMD_COMPONENT_ARM_DISARM,
                MavResult::MAV_RESULT_TEMPORARILY_REJECTED,
                245,
                190
            )]
        );
        let texts = texts(&fx);
        assert!(
            texts.iter().any(|t| t.starts_with("Arming refused")),
            "{texts:?}"
        );
        // A late retry gets the same answer again, and nothing is executed.
        fx = Effects::default();
        c.handle(
            3,
            0,
            &header(245),
            &long(MavCmd::MAV_CMD_COMPONENT_ARM_DISARM, 1.0, 2, 1),
            &done,
            &mut fx,
        );
        assert!(fx.command.is_none());
        assert_eq!(acks(&fx).len(), 1);
    }

    #[test]
    fn a_stranger_cannot_arm_and_a_command_for_another_system_is_ignored() {
        let mut c = core();
        let mut fx = Effects::default();
        let view = VehicleView::default();
        c.handle(
            0,
            0,
            &header(42),
            &long(MavCmd::MAV_CMD_COMPONENT_ARM_DISARM, 1.0, 0, 1),
            &view,
            &mut fx,
        );
        assert!(fx.command.is_none());
        assert_eq!(acks(&fx)[0].1, MavResult::MAV_RESULT_DENIED);
        let mut fx = Effects::default();
        c.handle(
            0,
            0,
            &header(245),
            &long(MavCmd::MAV_CMD_COMPONENT_ARM_DISARM, 1.0, 0, 7),
            &view,
            &mut fx,
        );
        assert!(fx.command.is_none() && fx.send.is_empty());
        assert_eq!(c.counters.not_for_us, 1);
        // Reads are open to anyone.
        let mut fx = Effects::default();
        c.handle(
            0,
            1,
            &header(42),
            &long(MavCmd::MAV_CMD_REQUEST_MESSAGE, 148.0, 0, 1),
            &view,
            &mut fx,
        );
        assert!(
            fx.send
                .iter()
                .any(|(to, m)| *to == To::Link(1) && matches!(m, MavMessage::AUTOPILOT_VERSION(_)))
        );
    }

    #[test]
    fn a_refused_upload_is_acked_with_the_reason_first_and_publishes_nothing() {
        let mut c = core();
        let view = status_with(CommandOutcome::default());
        let mut fx = Effects::default();
        let count = MavMessage::MISSION_COUNT(MISSION_COUNT_DATA {
            count: 1,
            target_system: 1,
            target_component: 1,
            mission_type: MavMissionType::MAV_MISSION_TYPE_MISSION,
            opaque_id: 0,
        });
        c.handle(0, 0, &header(245), &count, &view, &mut fx);
        // DO_SET_SERVO: an output this vehicle does not have.
        let bad = RawItem {
            command: 183,
            frame: 2,
            ..RawItem::default()
        };
        let peer = Peer {
            system: 245,
            component: 190,
        };
        let vehicle = Peer {
            system: 1,
            component: 1,
        };
        let item = rtflight_link::gcs::mission::item_message(vehicle, 0, &bad, false);
        let _ = peer;
        fx.send.clear();
        c.handle(1, 0, &header(245), &item, &view, &mut fx);
        assert!(fx.mission.is_none());
        let first = fx.send.first().map(|(_, m)| m.clone());
        let Some(MavMessage::MISSION_ACK(a)) = first else {
            panic!("the ACK is not first: {:?}", fx.send)
        };
        assert_eq!(a.mavtype, MavMissionResult::MAV_MISSION_UNSUPPORTED);
        assert!(matches!(
            fx.send.get(1),
            Some((_, MavMessage::STATUSTEXT(_)))
        ));
    }

    /// A view with home at 47.397742, 8.545594, 488 m.
    fn homed() -> VehicleView {
        let mut view = status_with(CommandOutcome::default());
        if let Some(s) = view.status.as_mut() {
            s.home.lat = 47.397742;
            s.home.lon = 8.545594;
        }
        view
    }

    /// Uploads `items` as `t` from system 245; the effects of the last item.
    fn upload(c: &mut Core, t: MavMissionType, items: &[RawItem], view: &VehicleView) -> Effects {
        let mut fx = Effects::default();
        let count = MavMessage::MISSION_COUNT(MISSION_COUNT_DATA {
            count: items.len() as u16,
            target_system: 1,
            target_component: 1,
            mission_type: t,
            opaque_id: 0,
        });
        c.handle(0, 0, &header(245), &count, view, &mut fx);
        let vehicle = Peer {
            system: 1,
            component: 1,
        };
        let plan = rtflight_link::gcs::mission::Plan::of(t).expect("a plan type");
        for (seq, item) in items.iter().enumerate() {
            fx = Effects::default();
            let m = rtflight_link::gcs::mission::plan_item_message(
                vehicle, plan, seq as u16, item, false,
            );
            c.handle(1, 0, &header(245), &m, view, &mut fx);
        }
        fx
    }

    /// The first message the core answers `m` from system 245 with.
    fn first_reply(c: &mut Core, m: &MavMessage, view: &VehicleView) -> Option<MavMessage> {
        let mut fx = Effects::default();
        c.handle(2, 0, &header(245), m, view, &mut fx);
        fx.send.first().map(|(_, m)| m.clone())
    }

    fn first_ack(fx: &Effects) -> (MavMissionResult, MavMissionType) {
        match fx.send.first() {
            Some((_, MavMessage::MISSION_ACK(a))) => (a.mavtype, a.mission_type),
            other => panic!("the ACK is not first: {other:?}"),
        }
    }

    fn global(command: u16, lat: f64, lon: f64, param1: f32, z: f32) -> RawItem {
        RawItem {
            command,
            frame: 6,
            autocontinue: 1,
            param1,
            x: (lat * 1e7) as i32,
            y: (lon * 1e7) as i32,
            z,
            ..RawItem::default()
        }
    }

    /// An inclusion square of ±0.001° about home (about ±111 m north, ±75 m east).
    fn square() -> Vec<RawItem> {
        [
            (0.001, -0.001),
            (0.001, 0.001),
            (-0.001, 0.001),
            (-0.001, -0.001),
        ]
        .iter()
        .map(|(dn, de)| global(5001, 47.397742 + dn, 8.545594 + de, 4.0, 0.0))
        .collect()
    }

    #[test]
    fn a_fence_and_rally_points_are_published_and_downloaded_with_their_type_and_id() {
        let mut c = core();
        let view = homed();
        let fx = upload(
            &mut c,
            MavMissionType::MAV_MISSION_TYPE_FENCE,
            &square(),
            &view,
        );
        assert_eq!(
            first_ack(&fx),
            (
                MavMissionResult::MAV_MISSION_ACCEPTED,
                MavMissionType::MAV_MISSION_TYPE_FENCE
            )
        );
        let update = fx.fence.expect("fence published");
        assert_eq!((update.id, update.fence.regions().count()), (1, 1));
        let rally = [global(5100, 47.3982, 8.5459, 0.0, 20.0)];
        let fx = upload(
            &mut c,
            MavMissionType::MAV_MISSION_TYPE_RALLY,
            &rally,
            &view,
        );
        let update = fx.fence.expect("rally published");
        assert_eq!(update.id, 2);
        assert_eq!(update.fence.regions().count(), 1, "the fence stays");
        assert_eq!(update.rally.points().len(), 1);
        // Download the fence: its count carries the id, its items the fence type.
        let list = MavMessage::MISSION_REQUEST_LIST(
            mavlink::dialects::common::MISSION_REQUEST_LIST_DATA {
                target_system: 1,
                target_component: 1,
                mission_type: MavMissionType::MAV_MISSION_TYPE_FENCE,
            },
        );
        let Some(MavMessage::MISSION_COUNT(n)) = first_reply(&mut c, &list, &view) else {
            panic!("no count")
        };
        assert_eq!(
            (n.count, n.opaque_id, n.mission_type),
            (4, 2, MavMissionType::MAV_MISSION_TYPE_FENCE)
        );
        let request =
            MavMessage::MISSION_REQUEST_INT(mavlink::dialects::common::MISSION_REQUEST_INT_DATA {
                seq: 3,
                target_system: 1,
                target_component: 1,
                mission_type: MavMissionType::MAV_MISSION_TYPE_FENCE,
            });
        let Some(MavMessage::MISSION_ITEM_INT(i)) = first_reply(&mut c, &request, &view) else {
            panic!("no item")
        };
        assert_eq!(
            (i.x, i.mission_type),
            (square()[3].x, MavMissionType::MAV_MISSION_TYPE_FENCE)
        );
        // The capabilities say so (QGroundControl downloads the fence and rally only then).
        let MavMessage::AUTOPILOT_VERSION(v) = autopilot_version(1) else {
            panic!()
        };
        assert!(v.capabilities.contains(
            MavProtocolCapability::MAV_PROTOCOL_CAPABILITY_MISSION_FENCE
                | MavProtocolCapability::MAV_PROTOCOL_CAPABILITY_MISSION_RALLY
        ));
    }

    #[test]
    fn a_mission_leaving_the_fence_is_refused_naming_the_item_and_the_flying_one_stays() {
        let mut c = core();
        let view = homed();
        upload(
            &mut c,
            MavMissionType::MAV_MISSION_TYPE_FENCE,
            &square(),
            &view,
        );
        let inside = [
            global(22, 47.397742, 8.545594, 0.0, 10.0),
            global(16, 47.3982, 8.5459, 0.0, 10.0),
        ];
        let fx = upload(
            &mut c,
            MavMissionType::MAV_MISSION_TYPE_MISSION,
            &inside,
            &view,
        );
        assert_eq!(first_ack(&fx).0, MavMissionResult::MAV_MISSION_ACCEPTED);
        let outside = [
            global(22, 47.397742, 8.545594, 0.0, 10.0),
            global(16, 47.3982, 8.5459, 0.0, 10.0),
            global(16, 47.3992, 8.5459, 0.0, 10.0),
        ];
        let fx = upload(
            &mut c,
            MavMissionType::MAV_MISSION_TYPE_MISSION,
            &outside,
            &view,
        );
        assert_eq!(
            first_ack(&fx).0,
            MavMissionResult::MAV_MISSION_INVALID_PARAM5_X
        );
        assert!(fx.mission.is_none());
        assert_eq!(texts(&fx), ["Mission refused: item 3 is outside the fence"]);
        assert_eq!(c.store.items, inside, "the mission flown stays");
        // A fence the stored mission leaves is taken, and said.
        let small: Vec<RawItem> = [
            (0.0002, -0.0002),
            (0.0002, 0.0002),
            (-0.0002, 0.0002),
            (-0.0002, -0.0002),
        ]
        .iter()
        .map(|(dn, de)| global(5001, 47.397742 + dn, 8.545594 + de, 4.0, 0.0))
        .collect();
        let fx = upload(
            &mut c,
            MavMissionType::MAV_MISSION_TYPE_FENCE,
            &small,
            &view,
        );
        assert_eq!(first_ack(&fx).0, MavMissionResult::MAV_MISSION_ACCEPTED);
        assert_eq!(
            texts(&fx),
            ["Geofence: mission item 2 is outside the fence"]
        );
    }

    #[test]
    fn before_home_a_mission_leaving_the_fence_s_regions_is_still_refused() {
        // The EKF fuses GPS only EKF2_REQ_GPS_H after the fix: no home, no local origin yet.
        let mut c = core();
        let mut view = status_with(CommandOutcome::default());
        if let Some(s) = view.status.as_mut() {
            s.home.valid = false;
        }
        view.local = None;
        upload(
            &mut c,
            MavMissionType::MAV_MISSION_TYPE_FENCE,
            &square(),
            &view,
        );
        let outside = [
            global(22, 47.397742, 8.545594, 0.0, 10.0),
            global(16, 47.3992, 8.5459, 0.0, 10.0),
        ];
        let fx = upload(
            &mut c,
            MavMissionType::MAV_MISSION_TYPE_MISSION,
            &outside,
            &view,
        );
        assert_eq!(
            first_ack(&fx).0,
            MavMissionResult::MAV_MISSION_INVALID_PARAM5_X
        );
        assert_eq!(texts(&fx), ["Mission refused: item 2 is outside the fence"]);
        let inside = [
            global(22, 47.397742, 8.545594, 0.0, 10.0),
            global(16, 47.3982, 8.5459, 0.0, 10.0),
        ];
        let fx = upload(
            &mut c,
            MavMissionType::MAV_MISSION_TYPE_MISSION,
            &inside,
            &view,
        );
        assert_eq!(first_ack(&fx).0, MavMissionResult::MAV_MISSION_ACCEPTED);
    }

    #[test]
    fn a_bad_fence_item_is_refused_by_number_and_the_fence_stays() {
        let mut c = core();
        let view = homed();
        upload(
            &mut c,
            MavMissionType::MAV_MISSION_TYPE_FENCE,
            &square(),
            &view,
        );
        let mut bad = square();
        bad[2].param1 = 3.0;
        let fx = upload(&mut c, MavMissionType::MAV_MISSION_TYPE_FENCE, &bad, &view);
        assert_eq!(
            first_ack(&fx),
            (
                MavMissionResult::MAV_MISSION_INVALID_PARAM1,
                MavMissionType::MAV_MISSION_TYPE_FENCE
            )
        );
        assert!(fx.fence.is_none());
        assert!(
            texts(&fx)[0].starts_with("Geofence refused: item 1: polygon vertex count"),
            "{:?}",
            texts(&fx)
        );
        assert_eq!(c.store.fence_items, square());
        let fx = upload(
            &mut c,
            MavMissionType::MAV_MISSION_TYPE_RALLY,
            &[global(16, 47.0, 8.0, 0.0, 5.0)],
            &view,
        );
        assert_eq!(first_ack(&fx).0, MavMissionResult::MAV_MISSION_UNSUPPORTED);
        assert!(
            texts(&fx)[0].starts_with("Rally points refused: item 1: command 16"),
            "{:?}",
            texts(&fx)
        );
        // Clearing the fence publishes an empty one.
        let mut fx = Effects::default();
        let clear =
            MavMessage::MISSION_CLEAR_ALL(mavlink::dialects::common::MISSION_CLEAR_ALL_DATA {
                target_system: 1,
                target_component: 1,
                mission_type: MavMissionType::MAV_MISSION_TYPE_FENCE,
            });
        c.handle(4, 0, &header(245), &clear, &view, &mut fx);
        assert_eq!(
            first_ack(&fx),
            (
                MavMissionResult::MAV_MISSION_ACCEPTED,
                MavMissionType::MAV_MISSION_TYPE_FENCE
            )
        );
        assert!(fx.fence.expect("cleared").fence.is_empty());
        assert!(fx.cleared.is_none(), "the mission is not cleared");
    }

    #[test]
    fn a_long_statustext_is_chunked_and_a_short_one_is_not() {
        let one = statustexts(MavSeverity::MAV_SEVERITY_INFO, "short", 9);
        assert_eq!(one.len(), 1);
        let text = "x".repeat(120);
        let many = statustexts(MavSeverity::MAV_SEVERITY_INFO, &text, 9);
        assert_eq!(many.len(), 3);
        for (i, m) in many.iter().enumerate() {
            let MavMessage::STATUSTEXT(t) = m else {
                panic!()
            };
            assert_eq!((t.id, t.chunk_seq), (9, i as u8));
        }
        assert_eq!(
            statustexts(MavSeverity::MAV_SEVERITY_INFO, &"y".repeat(100), 3).len(),
            3
        );
    }

    /// xorshift64*: deterministic random bytes without a dependency.
    struct Rng(u64);
    impl Rng {
        fn next(&mut self) -> u64 {
            self.0 ^= self.0 >> 12;
            self.0 ^= self.0 << 25;
            self.0 ^= self.0 >> 27;
            self.0.wrapping_mul(0x2545_F491_4F6C_DD1D)
        }
    }

    #[test]
    fn random_frames_on_the_receive_path_never_panic_and_the_core_still_answers() {
        // Every message id the dialect knows, decoded from random payloads (what a hostile or
        // broken link can make the crate hand us), from random senders, on random links.
        let ids: Vec<u32> = (0..20_000u32)
            .filter(|id| MavMessage::parse(MavlinkVersion::V2, *id, &[0u8; 255]).is_ok())
            .collect();
        assert!(ids.len() > 100, "only {} message ids", ids.len());
        let mut rng = Rng(0x5eed);
        let mut c = core();
        let mut fx = Effects::default();
        let mut decoded = 0;
        for step in 0..200_000u64 {
            let id = ids[(rng.next() % ids.len() as u64) as usize];
            let len = (rng.next() % 256) as usize;
            let payload: Vec<u8> = (0..len).map(|_| rng.next() as u8).collect();
            let Ok(message) = MavMessage::parse(MavlinkVersion::V2, id, &payload) else {
                continue;
            };
            decoded += 1;
            let sender = if rng.next().is_multiple_of(2) {
                245
            } else {
                (rng.next() % 256) as u8
            };
            let view = if rng.next().is_multiple_of(3) {
                status_with(CommandOutcome {
                    sequence: (rng.next() % 64) as u32,
                    result: CommandResult::ALL[(rng.next() % CommandResult::COUNT as u64) as usize],
                })
            } else {
                VehicleView::default()
            };
            c.handle(
                step * 1_000_000,
                (rng.next() % 3) as usize,
                &header(sender),
                &message,
                &view,
                &mut fx,
            );
            if step.is_multiple_of(16) {
                c.tick(
                    step * 1_000_000,
                    step as u32,
                    &view,
                    (0, 0),
                    None,
                    0,
                    &mut fx,
                );
            }
            fx = Effects::default();
        }
        assert!(decoded > 100_000, "only {decoded} frames decoded");
        // Still answering.
        let mut fx = Effects::default();
        c.handle(
            0,
            0,
            &header(255),
            &long(MavCmd::MAV_CMD_REQUEST_MESSAGE, 148.0, 0, 1),
            &VehicleView::default(),
            &mut fx,
        );
        assert!(
            fx.send
                .iter()
                .any(|(_, m)| matches!(m, MavMessage::AUTOPILOT_VERSION(_)))
        );
    }

    fn local_target(
        mask: u16,
        frame: mavlink::dialects::common::MavFrame,
        v: [f32; 3],
    ) -> MavMessage {
        MavMessage::SET_POSITION_TARGET_LOCAL_NED(
            mavlink::dialects::common::SET_POSITION_TARGET_LOCAL_NED_DATA {
                time_boot_ms: 0,
                x: 0.0,
                y: 0.0,
                z: -5.0,
                vx: v[0],
                vy: v[1],
                vz: v[2],
                afx: 0.0,
                afy: 0.0,
                afz: 0.0,
                yaw: 0.0,
                yaw_rate: 0.0,
                type_mask: mavlink::dialects::common::PositionTargetTypemask::from_bits_truncate(
                    mask,
                ),
                target_system: 1,
                target_component: 1,
                coordinate_frame: frame,
            },
        )
    }

    /// MAVSDK's set_position_ned: position and yaw.
    const POSITION_YAW: u16 = 8 | 16 | 32 | 64 | 128 | 256 | 2048;

    #[test]
    fn an_offboard_setpoint_is_published_with_the_next_sequence_and_refusals_are_said_once_a_second()
     {
        use mavlink::dialects::common::MavFrame;
        let mut c = core();
        let view = VehicleView::default();
        let mut fx = Effects::default();
        let good = local_target(POSITION_YAW, MavFrame::MAV_FRAME_LOCAL_NED, [0.0; 3]);
        c.handle(0, 0, &header(245), &good, &view, &mut fx);
        let sp = fx.offboard.take().expect("published");
        assert_eq!(sp.sequence, 1);
        assert!((sp.position.z + 5.0).abs() < f32::EPSILON);
        c.handle(1, 0, &header(245), &good, &view, &mut fx);
        assert_eq!(fx.offboard.take().map(|s| s.sequence), Some(2));
        // A frame PX4 does not take, named; the next refusal within a second is only counted.
        fx = Effects::default();
        let offset = local_target(POSITION_YAW, MavFrame::MAV_FRAME_LOCAL_OFFSET_NED, [0.0; 3]);
        c.handle(2, 0, &header(245), &offset, &view, &mut fx);
        assert!(fx.offboard.is_none());
        let said = texts(&fx).concat();
        assert!(
            said.starts_with("Offboard: SET_POSITION_TARGET_LOCAL_NED refused: frame 7"),
            "{said}"
        );
        fx = Effects::default();
        let fast = local_target(
            1 | 2 | 4 | 64 | 128 | 256 | 2048,
            MavFrame::MAV_FRAME_LOCAL_NED,
            [15.0, 0.0, 0.0],
        );
        c.handle(500_000_000, 0, &header(245), &fast, &view, &mut fx);
        assert!(fx.offboard.is_none() && texts(&fx).is_empty());
        c.handle(2_100_000_000, 0, &header(245), &fast, &view, &mut fx);
        let said = texts(&fx).concat();
        assert!(
            said.contains("horizontal velocity 15.00 is above the limit 12.00"),
            "{said}"
        );
        // A stranger's setpoints are never published.
        fx = Effects::default();
        c.handle(3_000_000_000, 1, &header(77), &good, &view, &mut fx);
        assert!(fx.offboard.is_none());
        assert!(texts(&fx).concat().contains("not accepted"));
        assert_eq!(
            (c.counters.offboard_accepted, c.counters.offboard_refused),
            (2, 4)
        );
    }

    #[test]
    fn random_offboard_fields_are_published_only_when_they_can_be_flown() {
        use mavlink::dialects::common::{
            AttitudeTargetTypemask, MavFrame, PositionTargetTypemask, SET_ATTITUDE_TARGET_DATA,
            SET_POSITION_TARGET_GLOBAL_INT_DATA,
        };
        let mut rng = Rng(0x0ff_b0a2d);
        let specials = [
            f32::NAN,
            f32::INFINITY,
            f32::NEG_INFINITY,
            0.0,
            -0.0,
            1e30,
            -1e30,
            1.0,
            -5.0,
            12.0,
            12.01,
        ];
        let value = |rng: &mut Rng| -> f32 {
            match rng.next() % 10 {
                0 => specials[(rng.next() % specials.len() as u64) as usize],
                1 => f32::from_bits(rng.next() as u32),
                _ => (rng.next() % 1000) as f32 / 100.0 - 5.0,
            }
        };
        let frames = [
            MavFrame::MAV_FRAME_LOCAL_NED,
            MavFrame::MAV_FRAME_BODY_NED,
            MavFrame::MAV_FRAME_LOCAL_OFFSET_NED,
            MavFrame::MAV_FRAME_GLOBAL_INT,
            MavFrame::MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
            MavFrame::MAV_FRAME_BODY_FRD,
        ];
        let limits = rtflight_config::Config::embedded_default()
            .unwrap()
            .offboard_limits();
        let mut c = core();
        let mut view = status_with(CommandOutcome::default());
        view.local = Some(rtflight_laws::estimation::LocalPosition {
            position: rtflight_laws::math::Vec3::zeros(),
            velocity: rtflight_laws::math::Vec3::zeros(),
            acceleration: rtflight_laws::math::Vec3::zeros(),
            heading: 0.3,
            xy_valid: true,
            z_valid: true,
            v_xy_valid: true,
            v_z_valid: true,
            ref_lat: 47.397742,
            ref_lon: 8.545594,
            ref_alt: 488.0,
            resets: Default::default(),
        });
        let (mut published, total) = (0u64, 20_000u64);
        for step in 0..total {
            let mask = (rng.next() % 4096) as u16;
            let frame = frames[(rng.next() % frames.len() as u64) as usize];
            let m = match rng.next() % 3 {
                0 => MavMessage::SET_POSITION_TARGET_LOCAL_NED(
                    mavlink::dialects::common::SET_POSITION_TARGET_LOCAL_NED_DATA {
                        time_boot_ms: 0,
                        x: value(&mut rng),
                        y: value(&mut rng),
                        z: value(&mut rng),
                        vx: value(&mut rng),
                        vy: value(&mut rng),
                        vz: value(&mut rng),
                        afx: value(&mut rng),
                        afy: value(&mut rng),
                        afz: value(&mut rng),
                        yaw: value(&mut rng),
                        yaw_rate: value(&mut rng),
                        type_mask: PositionTargetTypemask::from_bits_truncate(mask),
                        target_system: 1,
                        target_component: 1,
                        coordinate_frame: frame,
                    },
                ),
                1 => MavMessage::SET_POSITION_TARGET_GLOBAL_INT(
                    SET_POSITION_TARGET_GLOBAL_INT_DATA {
                        time_boot_ms: 0,
                        lat_int: 473_977_420 + (rng.next() % 2000) as i32 - 1000,
                        lon_int: rng.next() as i32,
                        alt: value(&mut rng),
                        vx: value(&mut rng),
                        vy: value(&mut rng),
                        vz: value(&mut rng),
                        afx: value(&mut rng),
                        afy: value(&mut rng),
                        afz: value(&mut rng),
                        yaw: value(&mut rng),
                        yaw_rate: value(&mut rng),
                        type_mask: PositionTargetTypemask::from_bits_truncate(mask),
                        target_system: 1,
                        target_component: 1,
                        coordinate_frame: frame,
                    },
                ),
                _ => MavMessage::SET_ATTITUDE_TARGET(SET_ATTITUDE_TARGET_DATA {
                    time_boot_ms: 0,
                    q: [
                        value(&mut rng),
                        value(&mut rng),
                        value(&mut rng),
                        value(&mut rng),
                    ],
                    body_roll_rate: value(&mut rng),
                    body_pitch_rate: value(&mut rng),
                    body_yaw_rate: value(&mut rng),
                    thrust: value(&mut rng),
                    target_system: 1,
                    target_component: 1,
                    type_mask: AttitudeTargetTypemask::from_bits_truncate(mask as u8),
                    thrust_body: [value(&mut rng), value(&mut rng), value(&mut rng)],
                }),
            };
            let mut fx = Effects::default();
            c.handle(step * 10_000_000, 0, &header(245), &m, &view, &mut fx);
            if let Some(sp) = fx.offboard {
                published += 1;
                assert_eq!(sp.check(&limits), Ok(()), "{m:?} → {sp:?}");
                assert_ne!(sp.control, rtflight_laws::mission::OffboardControl::None);
                let finite_or_unset =
                    |v: &rtflight_laws::math::Vec3| v.iter().all(|c| c.is_finite() || c.is_nan());
                assert!(
                    finite_or_unset(&sp.position) && finite_or_unset(&sp.velocity),
                    "{sp:?}"
                );
            }
        }
        assert_eq!(c.counters.offboard_accepted, published);
        assert_eq!(
            c.counters.offboard_accepted + c.counters.offboard_refused,
            total
        );
        assert!(
            published > 100,
            "only {published} of {total} random setpoints could be flown"
        );
    }
}
