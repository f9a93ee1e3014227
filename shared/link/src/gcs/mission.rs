//! The MAVLink mission protocol, vehicle side (mavlink devguide `services/mission.md`,
//! mavlink-reference.md §4.5), without I/O or clocks: messages and the time in, replies out.
//!
//! - Upload: MISSION_COUNT → we request each item in order with MISSION_REQUEST_INT (an
//!   out-of-order or missing item is requested again, 250 ms apart, 5 retries, then the
//!   transfer is cancelled) → after the last item the whole list is validated and the
//!   mission replaced in one go (or refused with the result and the item, the old mission
//!   flying on). `count = 0` clears.
//! - Download: MISSION_REQUEST_LIST → MISSION_COUNT (with the mission's opaque id) → each
//!   requested item as MISSION_ITEM_INT (legacy MISSION_REQUEST answered the same way).
//! - The three plan types (MISSION, FENCE, RALLY: MAVLink 2's `mission_type`) are stored
//!   separately and move through the same state machine; the type of a transfer is the one
//!   its MISSION_COUNT or MISSION_REQUEST_LIST named, and an item of another type is not
//!   part of it. MISSION_CLEAR_ALL with MAV_MISSION_TYPE_ALL clears all three.

use mavlink::dialects::common::{
    MISSION_ACK_DATA, MISSION_COUNT_DATA, MISSION_ITEM_INT_DATA, MISSION_REQUEST_INT_DATA, MavCmd,
    MavFrame, MavMessage, MavMissionResult, MavMissionType,
};
use num_traits::{FromPrimitive, ToPrimitive};
use rtflight_laws::mission::MAX_MISSION_ITEMS;
use rtflight_laws::mission::geofence::{MAX_FENCE_ITEMS, MAX_RALLY_POINTS};
use rtflight_laws::mission::mavlink_items::RawItem;

/// Timeout for one item request before it is sent again [ns] (devguide: 250 ms).
pub const ITEM_TIMEOUT_NS: u64 = 250_000_000;
/// Retries of one request before the transfer is cancelled (devguide: 5).
pub const MAX_RETRIES: u32 = 5;
/// A download with no request for this long is over [ns].
pub const DOWNLOAD_IDLE_NS: u64 = 5_000_000_000;

/// Who a reply goes to.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Peer {
    /// System id.
    pub system: u8,
    /// Component id.
    pub component: u8,
}

/// Which of the vehicle's plans a transfer is about.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Plan {
    /// The mission.
    Mission,
    /// The geofence.
    Fence,
    /// The rally points.
    Rally,
}

impl Plan {
    /// The plan of a MAVLink `mission_type` (`None` for MAV_MISSION_TYPE_ALL).
    pub fn of(t: MavMissionType) -> Option<Plan> {
        match t {
            MavMissionType::MAV_MISSION_TYPE_MISSION => Some(Plan::Mission),
            MavMissionType::MAV_MISSION_TYPE_FENCE => Some(Plan::Fence),
            MavMissionType::MAV_MISSION_TYPE_RALLY => Some(Plan::Rally),
            _ => None,
        }
    }

    /// Its MAVLink `mission_type`.
    pub fn mission_type(self) -> MavMissionType {
        match self {
            Plan::Mission => MavMissionType::MAV_MISSION_TYPE_MISSION,
            Plan::Fence => MavMissionType::MAV_MISSION_TYPE_FENCE,
            Plan::Rally => MavMissionType::MAV_MISSION_TYPE_RALLY,
        }
    }

    /// The most items the vehicle stores of it.
    pub fn capacity(self) -> usize {
        match self {
            Plan::Mission => MAX_MISSION_ITEMS,
            Plan::Fence => MAX_FENCE_ITEMS,
            Plan::Rally => MAX_RALLY_POINTS,
        }
    }
}

/// What a finished upload asks the stack to do.
#[derive(Debug, Clone, PartialEq)]
pub enum Upload {
    /// Replace the plan with these items (to be validated by the caller, which then
    /// accepts or refuses with [`MissionProtocol::finish_upload`]).
    Replace(Plan, Vec<RawItem>),
    /// Clear these plans.
    Clear(&'static [Plan]),
}

/// Every plan (MISSION_CLEAR_ALL with MAV_MISSION_TYPE_ALL).
pub const ALL_PLANS: &[Plan] = &[Plan::Mission, Plan::Fence, Plan::Rally];

#[derive(Debug, Clone, PartialEq)]
enum State {
    Idle,
    Receiving {
        peer: Peer,
        plan: Plan,
        count: u16,
        items: Vec<RawItem>,
        last_request_ns: u64,
        retries: u32,
    },
    /// The items are with the caller for validation; the ACK carries `mission_type`.
    Validating {
        peer: Peer,
        mission_type: MavMissionType,
    },
    Sending {
        peer: Peer,
        plan: Plan,
        last_activity_ns: u64,
    },
}

/// The vehicle's side of the mission protocol for one link.
#[derive(Debug, Clone, PartialEq)]
pub struct MissionProtocol {
    state: State,
    /// Uploads cancelled after the retries ran out.
    pub timeouts: u64,
}

impl Default for MissionProtocol {
    fn default() -> Self {
        Self::new()
    }
}

/// MISSION_ACK to `peer`.
pub fn ack(
    peer: Peer,
    result: MavMissionResult,
    mission_type: MavMissionType,
    id: u32,
) -> MavMessage {
    MavMessage::MISSION_ACK(MISSION_ACK_DATA {
        target_system: peer.system,
        target_component: peer.component,
        mavtype: result,
        mission_type,
        opaque_id: id,
    })
}

fn request(peer: Peer, plan: Plan, seq: u16) -> MavMessage {
    MavMessage::MISSION_REQUEST_INT(MISSION_REQUEST_INT_DATA {
        seq,
        target_system: peer.system,
        target_component: peer.component,
        mission_type: plan.mission_type(),
    })
}

/// MISSION_ITEM_INT `seq` of `item` to `peer` (`current` marks the item being flown).
pub fn item_message(peer: Peer, seq: u16, item: &RawItem, current: bool) -> MavMessage {
    plan_item_message(peer, Plan::Mission, seq, item, current)
}

/// MISSION_ITEM_INT `seq` of `item` of `plan` to `peer`.
pub fn plan_item_message(
    peer: Peer,
    plan: Plan,
    seq: u16,
    item: &RawItem,
    current: bool,
) -> MavMessage {
    MavMessage::MISSION_ITEM_INT(MISSION_ITEM_INT_DATA {
        param1: item.param1,
        param2: item.param2,
        param3: item.param3,
        param4: item.param4,
        x: item.x,
        y: item.y,
        z: item.z,
        seq,
        command: MavCmd::from_u16(item.command).unwrap_or(MavCmd::MAV_CMD_NAV_WAYPOINT),
        target_system: peer.system,
        target_component: peer.component,
        frame: MavFrame::from_u8(item.frame).unwrap_or(MavFrame::MAV_FRAME_GLOBAL_RELATIVE_ALT_INT),
        current: u8::from(current),
        autocontinue: item.autocontinue,
        mission_type: plan.mission_type(),
    })
}

fn raw_of(m: &MISSION_ITEM_INT_DATA) -> RawItem {
    RawItem {
        command: m.command.to_u16().unwrap_or(0),
        frame: m.frame.to_u8().unwrap_or(u8::MAX),
        autocontinue: m.autocontinue,
        param1: m.param1,
        param2: m.param2,
        param3: m.param3,
        param4: m.param4,
        x: m.x,
        y: m.y,
        z: m.z,
    }
}

/// The stored plans a download reads.
pub trait MissionStore {
    /// The items of `plan`.
    fn items(&self, plan: Plan) -> &[RawItem];
    /// The opaque id of `plan`.
    fn id(&self, plan: Plan) -> u32;
    /// The mission item being flown.
    fn current(&self) -> u16;
}

impl MissionProtocol {
    /// An idle protocol.
    pub fn new() -> Self {
        Self {
            state: State::Idle,
            timeouts: 0,
        }
    }

    /// `true` while an upload is in progress (being received or validated): a download or a
    /// clear must wait.
    fn uploading(&self) -> bool {
        matches!(
            self.state,
            State::Receiving { .. } | State::Validating { .. }
        )
    }

    /// `true` while an upload or download is in progress.
    pub fn busy(&self) -> bool {
        self.state != State::Idle
    }

    /// Handles a mission message from `from` at `now_ns`; returns the replies, and a
    /// finished upload for the caller to validate.
    pub fn on_message(
        &mut self,
        now_ns: u64,
        from: Peer,
        message: &MavMessage,
        store: &dyn MissionStore,
        out: &mut Vec<MavMessage>,
    ) -> Option<Upload> {
        match message {
            MavMessage::MISSION_COUNT(m) => self.on_count(now_ns, from, m, out),
            MavMessage::MISSION_ITEM_INT(m) => self.on_item(now_ns, from, m, out),
            MavMessage::MISSION_REQUEST_LIST(m) => {
                self.on_request_list(now_ns, from, m.mission_type, store, out);
                None
            }
            MavMessage::MISSION_REQUEST_INT(MISSION_REQUEST_INT_DATA {
                seq,
                mission_type: t,
                ..
            })
            | MavMessage::MISSION_REQUEST(mavlink::dialects::common::MISSION_REQUEST_DATA {
                seq,
                mission_type: t,
                ..
            }) => {
                let plan = Plan::of(*t)?;
                match store.items(plan).get(usize::from(*seq)) {
                    Some(item) => {
                        if let State::Sending {
                            last_activity_ns, ..
                        } = &mut self.state
                        {
                            *last_activity_ns = now_ns;
                        }
                        let current = plan == Plan::Mission && *seq == store.current();
                        out.push(plan_item_message(from, plan, *seq, item, current));
                    }
                    None => out.push(ack(
                        from,
                        MavMissionResult::MAV_MISSION_INVALID_SEQUENCE,
                        *t,
                        0,
                    )),
                }
                None
            }
            MavMessage::MISSION_ACK(_) => {
                match &self.state {
                    State::Sending { peer, .. } if *peer == from => self.state = State::Idle,
                    // The GCS cancels its upload.
                    State::Receiving { peer, .. } if *peer == from => self.state = State::Idle,
                    _ => {}
                }
                None
            }
            MavMessage::MISSION_CLEAR_ALL(m) => {
                let plans: &'static [Plan] = match Plan::of(m.mission_type) {
                    Some(Plan::Mission) => &[Plan::Mission],
                    Some(Plan::Fence) => &[Plan::Fence],
                    Some(Plan::Rally) => &[Plan::Rally],
                    None => ALL_PLANS,
                };
                if self.uploading() {
                    out.push(ack(
                        from,
                        MavMissionResult::MAV_MISSION_DENIED,
                        m.mission_type,
                        0,
                    ));
                    return None;
                }
                self.state = State::Validating {
                    peer: from,
                    mission_type: m.mission_type,
                };
                Some(Upload::Clear(plans))
            }
            _ => None,
        }
    }

    fn on_count(
        &mut self,
        now_ns: u64,
        from: Peer,
        m: &MISSION_COUNT_DATA,
        out: &mut Vec<MavMessage>,
    ) -> Option<Upload> {
        let Some(plan) = Plan::of(m.mission_type) else {
            out.push(ack(
                from,
                MavMissionResult::MAV_MISSION_UNSUPPORTED,
                m.mission_type,
                0,
            ));
            return None;
        };
        if let State::Receiving { peer, .. } | State::Validating { peer, .. } = &self.state
            && *peer != from
        {
            out.push(ack(
                from,
                MavMissionResult::MAV_MISSION_DENIED,
                m.mission_type,
                0,
            ));
            return None;
        }
        if m.count == 0 {
            self.state = State::Validating {
                peer: from,
                mission_type: m.mission_type,
            };
            return Some(Upload::Clear(match plan {
                Plan::Mission => &[Plan::Mission],
                Plan::Fence => &[Plan::Fence],
                Plan::Rally => &[Plan::Rally],
            }));
        }
        if usize::from(m.count) > plan.capacity() {
            self.state = State::Idle;
            out.push(ack(
                from,
                MavMissionResult::MAV_MISSION_NO_SPACE,
                m.mission_type,
                0,
            ));
            return None;
        }
        self.state = State::Receiving {
            peer: from,
            plan,
            count: m.count,
            items: Vec::with_capacity(usize::from(m.count)),
            last_request_ns: now_ns,
            retries: 0,
        };
        out.push(request(from, plan, 0));
        None
    }

    fn on_item(
        &mut self,
        now_ns: u64,
        from: Peer,
        m: &MISSION_ITEM_INT_DATA,
        out: &mut Vec<MavMessage>,
    ) -> Option<Upload> {
        let State::Receiving {
            peer,
            plan,
            count,
            items,
            last_request_ns,
            retries,
        } = &mut self.state
        else {
            return None;
        };
        if *peer != from || Plan::of(m.mission_type) != Some(*plan) {
            return None;
        }
        let expected = items.len() as u16;
        if m.seq != expected {
            // Out of order: ask for the one we need (a duplicate of an earlier one is a late
            // retry and is ignored).
            if m.seq > expected {
                out.push(request(*peer, *plan, expected));
                *last_request_ns = now_ns;
            }
            return None;
        }
        items.push(raw_of(m));
        *retries = 0;
        *last_request_ns = now_ns;
        if items.len() == usize::from(*count) {
            let items = core::mem::take(items);
            let plan = *plan;
            self.state = State::Validating {
                peer: *peer,
                mission_type: plan.mission_type(),
            };
            return Some(Upload::Replace(plan, items));
        }
        out.push(request(*peer, *plan, items.len() as u16));
        None
    }

    fn on_request_list(
        &mut self,
        now_ns: u64,
        from: Peer,
        t: MavMissionType,
        store: &dyn MissionStore,
        out: &mut Vec<MavMessage>,
    ) {
        let Some(plan) = Plan::of(t) else {
            out.push(ack(from, MavMissionResult::MAV_MISSION_UNSUPPORTED, t, 0));
            return;
        };
        if self.uploading() {
            out.push(ack(from, MavMissionResult::MAV_MISSION_DENIED, t, 0));
            return;
        }
        let items = store.items(plan);
        out.push(MavMessage::MISSION_COUNT(MISSION_COUNT_DATA {
            count: items.len() as u16,
            target_system: from.system,
            target_component: from.component,
            mission_type: t,
            opaque_id: store.id(plan),
        }));
        self.state = if items.is_empty() {
            State::Idle
        } else {
            State::Sending {
                peer: from,
                plan,
                last_activity_ns: now_ns,
            }
        };
    }

    /// Ends the upload the caller validated: MISSION_ACK with `result` (and, when accepted,
    /// the new plan's `id`) to the uploader, for the type it uploaded.
    pub fn finish_upload(&mut self, result: MavMissionResult, id: u32, out: &mut Vec<MavMessage>) {
        if let State::Validating { peer, mission_type } = self.state {
            out.push(ack(peer, result, mission_type, id));
        }
        self.state = State::Idle;
    }

    /// Re-requests a missing item after its timeout; cancels after the retries (the old
    /// plan stays). Idle downloads end.
    pub fn tick(&mut self, now_ns: u64, out: &mut Vec<MavMessage>) {
        match &mut self.state {
            State::Receiving {
                peer,
                plan,
                items,
                last_request_ns,
                retries,
                ..
            } => {
                if now_ns.saturating_sub(*last_request_ns) < ITEM_TIMEOUT_NS {
                    return;
                }
                if *retries >= MAX_RETRIES {
                    out.push(ack(
                        *peer,
                        MavMissionResult::MAV_MISSION_OPERATION_CANCELLED,
                        plan.mission_type(),
                        0,
                    ));
                    self.timeouts += 1;
                    self.state = State::Idle;
                    return;
                }
                *retries += 1;
                *last_request_ns = now_ns;
                out.push(request(*peer, *plan, items.len() as u16));
            }
            State::Sending {
                last_activity_ns, ..
            } if now_ns.saturating_sub(*last_activity_ns) > DOWNLOAD_IDLE_NS => {
                self.state = State::Idle;
            }
            _ => {}
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    struct Store(Vec<RawItem>);
    impl MissionStore for Store {
        fn items(&self, plan: Plan) -> &[RawItem] {
            match plan {
                Plan::Mission => &self.0,
                Plan::Fence | Plan::Rally => &[],
            }
        }
        fn id(&self, _: Plan) -> u32 {
            7
        }
        fn current(&self) -> u16 {
            0
        }
    }

    const GCS: Peer = Peer {
        system: 245,
        component: 190,
    };

    fn count(n: u16) -> MavMessage {
        MavMessage::MISSION_COUNT(MISSION_COUNT_DATA {
            count: n,
            target_system: 1,
            target_component: 1,
            mission_type: MavMissionType::MAV_MISSION_TYPE_MISSION,
            opaque_id: 0,
        })
    }

    fn item(seq: u16) -> MavMessage {
        let raw = RawItem {
            command: 16,
            frame: 6,
            autocontinue: 1,
            x: 473_977_420 + i32::from(seq),
            y: 85_455_940,
            z: 10.0,
            ..RawItem::default()
        };
        item_message(GCS, seq, &raw, false)
    }

    fn requested(out: &[MavMessage]) -> Vec<(u16, u8)> {
        out.iter()
            .filter_map(|m| match m {
                MavMessage::MISSION_REQUEST_INT(r) => Some((r.seq, r.target_system)),
                _ => None,
            })
            .collect()
    }

    #[test]
    fn an_upload_requests_each_item_in_order_from_the_uploader_and_hands_over_all_of_them() {
        let store = Store(vec![]);
        let mut p = MissionProtocol::new();
        let mut out = vec![];
        assert_eq!(p.on_message(0, GCS, &count(3), &store, &mut out), None);
        assert_eq!(requested(&out), vec![(0, 245)]);
        out.clear();
        assert_eq!(p.on_message(1, GCS, &item(0), &store, &mut out), None);
        // Out of order: item 1 is asked for again.
        assert_eq!(p.on_message(2, GCS, &item(2), &store, &mut out), None);
        assert_eq!(requested(&out), vec![(1, 245), (1, 245)]);
        out.clear();
        p.on_message(3, GCS, &item(1), &store, &mut out);
        let done = p.on_message(4, GCS, &item(2), &store, &mut out);
        let Some(Upload::Replace(Plan::Mission, items)) = done else {
            panic!("upload not handed over: {done:?}");
        };
        assert_eq!(items.len(), 3);
        assert_eq!(items[2].x, 473_977_422);
        out.clear();
        p.finish_upload(MavMissionResult::MAV_MISSION_ACCEPTED, 8, &mut out);
        let MavMessage::MISSION_ACK(a) = &out[0] else {
            panic!("no ack")
        };
        assert_eq!(a.mavtype, MavMissionResult::MAV_MISSION_ACCEPTED);
        assert_eq!(
            (a.target_system, a.target_component, a.opaque_id),
            (245, 190, 8)
        );
        assert!(!p.busy());
    }

    #[test]
    fn a_silent_uploader_is_asked_again_then_the_upload_is_cancelled() {
        let store = Store(vec![]);
        let mut p = MissionProtocol::new();
        let mut out = vec![];
        p.on_message(0, GCS, &count(2), &store, &mut out);
        out.clear();
        let mut t = 0;
        for _ in 0..MAX_RETRIES {
            t += ITEM_TIMEOUT_NS;
            p.tick(t, &mut out);
        }
        assert_eq!(requested(&out).len(), MAX_RETRIES as usize);
        out.clear();
        p.tick(t + ITEM_TIMEOUT_NS, &mut out);
        let MavMessage::MISSION_ACK(a) = &out[0] else {
            panic!("not cancelled")
        };
        assert_eq!(a.mavtype, MavMissionResult::MAV_MISSION_OPERATION_CANCELLED);
        assert!(!p.busy());
        assert_eq!(p.timeouts, 1);
    }

    #[test]
    fn a_download_returns_the_stored_items_and_the_mission_id() {
        let stored = vec![
            RawItem {
                command: 22,
                frame: 3,
                z: 10.0,
                ..RawItem::default()
            },
            RawItem {
                command: 20,
                frame: 2,
                ..RawItem::default()
            },
        ];
        let store = Store(stored.clone());
        let mut p = MissionProtocol::new();
        let mut out = vec![];
        p.on_message(
            0,
            GCS,
            &MavMessage::MISSION_REQUEST_LIST(
                mavlink::dialects::common::MISSION_REQUEST_LIST_DATA {
                    target_system: 1,
                    target_component: 1,
                    mission_type: MavMissionType::MAV_MISSION_TYPE_MISSION,
                },
            ),
            &store,
            &mut out,
        );
        let MavMessage::MISSION_COUNT(c) = &out[0] else {
            panic!("no count")
        };
        assert_eq!((c.count, c.opaque_id, c.target_system), (2, 7, 245));
        for seq in 0..2u16 {
            out.clear();
            p.on_message(
                1,
                GCS,
                &MavMessage::MISSION_REQUEST_INT(MISSION_REQUEST_INT_DATA {
                    seq,
                    target_system: 1,
                    target_component: 1,
                    mission_type: MavMissionType::MAV_MISSION_TYPE_MISSION,
                }),
                &store,
                &mut out,
            );
            let MavMessage::MISSION_ITEM_INT(i) = &out[0] else {
                panic!("no item")
            };
            assert_eq!(raw_of(i), stored[usize::from(seq)]);
        }
    }

    #[test]
    fn a_second_uploader_is_refused_while_one_is_uploading_and_too_many_items_do_not_fit() {
        let store = Store(vec![]);
        let mut p = MissionProtocol::new();
        let mut out = vec![];
        p.on_message(0, GCS, &count(2), &store, &mut out);
        out.clear();
        let other = Peer {
            system: 255,
            component: 190,
        };
        p.on_message(0, other, &count(2), &store, &mut out);
        let MavMessage::MISSION_ACK(a) = &out[0] else {
            panic!("no ack")
        };
        assert_eq!(a.mavtype, MavMissionResult::MAV_MISSION_DENIED);
        let mut p = MissionProtocol::new();
        out.clear();
        p.on_message(
            0,
            GCS,
            &count(MAX_MISSION_ITEMS as u16 + 1),
            &store,
            &mut out,
        );
        let MavMessage::MISSION_ACK(a) = &out[0] else {
            panic!("no ack")
        };
        assert_eq!(a.mavtype, MavMissionResult::MAV_MISSION_NO_SPACE);
    }

    fn typed_count(n: u16, t: MavMissionType) -> MavMessage {
        MavMessage::MISSION_COUNT(MISSION_COUNT_DATA {
            count: n,
            target_system: 1,
            target_component: 1,
            mission_type: t,
            opaque_id: 0,
        })
    }

    fn typed_item(seq: u16, plan: Plan) -> MavMessage {
        let raw = RawItem {
            command: 5100,
            frame: 6,
            x: 473_977_420,
            y: 85_455_940,
            z: 10.0,
            ..RawItem::default()
        };
        plan_item_message(GCS, plan, seq, &raw, false)
    }

    #[test]
    fn a_fence_or_rally_upload_keeps_its_type_from_count_to_ack_and_ignores_other_types() {
        let store = Store(vec![]);
        for (plan, t) in [
            (Plan::Fence, MavMissionType::MAV_MISSION_TYPE_FENCE),
            (Plan::Rally, MavMissionType::MAV_MISSION_TYPE_RALLY),
        ] {
            let mut p = MissionProtocol::new();
            let mut out = vec![];
            p.on_message(0, GCS, &typed_count(2, t), &store, &mut out);
            let MavMessage::MISSION_REQUEST_INT(r) = &out[0] else {
                panic!("no request")
            };
            assert_eq!((r.seq, r.mission_type), (0, t));
            // A mission item is not part of a fence transfer.
            assert_eq!(p.on_message(1, GCS, &item(0), &store, &mut out), None);
            p.on_message(2, GCS, &typed_item(0, plan), &store, &mut out);
            let done = p.on_message(3, GCS, &typed_item(1, plan), &store, &mut out);
            assert!(
                matches!(&done, Some(Upload::Replace(q, items)) if *q == plan && items.len() == 2),
                "{done:?}"
            );
            out.clear();
            p.finish_upload(MavMissionResult::MAV_MISSION_ACCEPTED, 3, &mut out);
            let MavMessage::MISSION_ACK(a) = &out[0] else {
                panic!("no ack")
            };
            assert_eq!((a.mission_type, a.opaque_id), (t, 3));
        }
        // Room: 64 fence items, 8 rally points.
        let mut p = MissionProtocol::new();
        let mut out = vec![];
        p.on_message(
            0,
            GCS,
            &typed_count(9, MavMissionType::MAV_MISSION_TYPE_RALLY),
            &store,
            &mut out,
        );
        let MavMessage::MISSION_ACK(a) = &out[0] else {
            panic!("no ack")
        };
        assert_eq!(a.mavtype, MavMissionResult::MAV_MISSION_NO_SPACE);
    }

    #[test]
    fn clear_all_clears_every_plan_and_a_typed_clear_only_its_own() {
        let store = Store(vec![]);
        let clear = |t| {
            MavMessage::MISSION_CLEAR_ALL(mavlink::dialects::common::MISSION_CLEAR_ALL_DATA {
                target_system: 1,
                target_component: 1,
                mission_type: t,
            })
        };
        let mut p = MissionProtocol::new();
        let mut out = vec![];
        let all = p.on_message(
            0,
            GCS,
            &clear(MavMissionType::MAV_MISSION_TYPE_ALL),
            &store,
            &mut out,
        );
        assert_eq!(all, Some(Upload::Clear(ALL_PLANS)));
        p.finish_upload(MavMissionResult::MAV_MISSION_ACCEPTED, 1, &mut out);
        let fence = p.on_message(
            0,
            GCS,
            &clear(MavMissionType::MAV_MISSION_TYPE_FENCE),
            &store,
            &mut out,
        );
        assert_eq!(fence, Some(Upload::Clear(&[Plan::Fence])));
        let empty = p.on_message(
            0,
            GCS,
            &typed_count(0, MavMissionType::MAV_MISSION_TYPE_RALLY),
            &store,
            &mut out,
        );
        assert_eq!(
            empty,
            Some(Upload::Clear(&[Plan::Rally])),
            "a count of 0 clears too"
        );
    }
}
