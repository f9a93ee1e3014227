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
//! - Only the MISSION type is stored: fence and rally lists download empty, and a non-empty
//!   fence or rally upload is refused with MAV_MISSION_UNSUPPORTED.

use mavlink::dialects::common::{
    MISSION_ACK_DATA, MISSION_COUNT_DATA, MISSION_ITEM_INT_DATA, MISSION_REQUEST_INT_DATA, MavCmd,
    MavFrame, MavMessage, MavMissionResult, MavMissionType,
};
use num_traits::{FromPrimitive, ToPrimitive};
use rtflight_laws::mission::MAX_MISSION_ITEMS;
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

/// What a finished upload asks the stack to do.
#[derive(Debug, Clone, PartialEq)]
pub enum Upload {
    /// Replace the mission with these items (to be validated by the caller, which then
    /// accepts or refuses with [`MissionProtocol::finish_upload`]).
    Replace(Vec<RawItem>),
    /// Clear the mission.
    Clear,
}

#[derive(Debug, Clone, PartialEq)]
enum State {
    Idle,
    Receiving {
        peer: Peer,
        count: u16,
        items: Vec<RawItem>,
        last_request_ns: u64,
        retries: u32,
    },
    /// The items are with the caller for validation.
    Validating {
        peer: Peer,
    },
    Sending {
        peer: Peer,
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

fn mission_type(t: MavMissionType) -> bool {
    t == MavMissionType::MAV_MISSION_TYPE_MISSION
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

fn request(peer: Peer, seq: u16) -> MavMessage {
    MavMessage::MISSION_REQUEST_INT(MISSION_REQUEST_INT_DATA {
        seq,
        target_system: peer.system,
        target_component: peer.component,
        mission_type: MavMissionType::MAV_MISSION_TYPE_MISSION,
    })
}

/// MISSION_ITEM_INT `seq` of `item` to `peer` (`current` marks the item being flown).
pub fn item_message(peer: Peer, seq: u16, item: &RawItem, current: bool) -> MavMessage {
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
        mission_type: MavMissionType::MAV_MISSION_TYPE_MISSION,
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

/// The stored mission a download reads.
pub trait MissionStore {
    /// The items.
    fn items(&self) -> &[RawItem];
    /// Its opaque id.
    fn id(&self) -> u32;
    /// The item being flown.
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
            MavMessage::MISSION_COUNT(m) => {
                if !mission_type(m.mission_type) {
                    out.push(ack(
                        from,
                        if m.count == 0 {
                            MavMissionResult::MAV_MISSION_ACCEPTED
                        } else {
                            MavMissionResult::MAV_MISSION_UNSUPPORTED
                        },
                        m.mission_type,
                        0,
                    ));
                    return None;
                }
                if let State::Receiving { peer, .. } | State::Validating { peer } = &self.state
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
                    self.state = State::Validating { peer: from };
                    return Some(Upload::Clear);
                }
                if usize::from(m.count) > MAX_MISSION_ITEMS {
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
                    count: m.count,
                    items: Vec::with_capacity(usize::from(m.count)),
                    last_request_ns: now_ns,
                    retries: 0,
                };
                out.push(request(from, 0));
                None
            }
            MavMessage::MISSION_ITEM_INT(m) => {
                let State::Receiving {
                    peer,
                    count,
                    items,
                    last_request_ns,
                    retries,
                } = &mut self.state
                else {
                    return None;
                };
                if *peer != from || !mission_type(m.mission_type) {
                    return None;
                }
                let expected = items.len() as u16;
                if m.seq != expected {
                    // Out of order: ask for the one we need (a duplicate of an earlier one is
                    // a late retry and is ignored).
                    if m.seq > expected {
                        out.push(request(*peer, expected));
                        *last_request_ns = now_ns;
                    }
                    return None;
                }
                items.push(raw_of(m));
                *retries = 0;
                *last_request_ns = now_ns;
                if items.len() == usize::from(*count) {
                    let items = core::mem::take(items);
                    self.state = State::Validating { peer: *peer };
                    return Some(Upload::Replace(items));
                }
                out.push(request(*peer, items.len() as u16));
                None
            }
            MavMessage::MISSION_REQUEST_LIST(m) => {
                if !mission_type(m.mission_type) {
                    out.push(MavMessage::MISSION_COUNT(MISSION_COUNT_DATA {
                        count: 0,
                        target_system: from.system,
                        target_component: from.component,
                        mission_type: m.mission_type,
                        opaque_id: 0,
                    }));
                    return None;
                }
                if self.uploading() {
                    out.push(ack(
                        from,
                        MavMissionResult::MAV_MISSION_DENIED,
                        m.mission_type,
                        0,
                    ));
                    return None;
                }
                self.state = State::Sending {
                    peer: from,
                    last_activity_ns: now_ns,
                };
                out.push(MavMessage::MISSION_COUNT(MISSION_COUNT_DATA {
                    count: store.items().len() as u16,
                    target_system: from.system,
                    target_component: from.component,
                    mission_type: m.mission_type,
                    opaque_id: store.id(),
                }));
                if store.items().is_empty() {
                    self.state = State::Idle;
                }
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
                if !mission_type(*t) {
                    return None;
                }
                match store.items().get(usize::from(*seq)) {
                    Some(item) => {
                        if let State::Sending {
                            last_activity_ns, ..
                        } = &mut self.state
                        {
                            *last_activity_ns = now_ns;
                        }
                        out.push(item_message(from, *seq, item, *seq == store.current()));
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
            MavMessage::MISSION_ACK(m) => {
                match &self.state {
                    State::Sending { peer, .. } if *peer == from => self.state = State::Idle,
                    // The GCS cancels its upload.
                    State::Receiving { peer, .. } if *peer == from => self.state = State::Idle,
                    _ => {}
                }
                let _ = m;
                None
            }
            MavMessage::MISSION_CLEAR_ALL(m) => {
                if !mission_type(m.mission_type) {
                    out.push(ack(
                        from,
                        MavMissionResult::MAV_MISSION_ACCEPTED,
                        m.mission_type,
                        0,
                    ));
                    return None;
                }
                if self.uploading() {
                    out.push(ack(
                        from,
                        MavMissionResult::MAV_MISSION_DENIED,
                        m.mission_type,
                        0,
                    ));
                    return None;
                }
                self.state = State::Validating { peer: from };
                Some(Upload::Clear)
            }
            _ => None,
        }
    }

    /// Ends the upload the caller validated: MISSION_ACK with `result` (and, when accepted,
    /// the new mission's `id`) to the uploader.
    pub fn finish_upload(&mut self, result: MavMissionResult, id: u32, out: &mut Vec<MavMessage>) {
        if let State::Validating { peer } = self.state {
            out.push(ack(
                peer,
                result,
                MavMissionType::MAV_MISSION_TYPE_MISSION,
                id,
            ));
        }
        self.state = State::Idle;
    }

    /// Re-requests a missing item after its timeout; cancels after the retries (the old
    /// mission stays). Idle downloads end.
    pub fn tick(&mut self, now_ns: u64, out: &mut Vec<MavMessage>) {
        match &mut self.state {
            State::Receiving {
                peer,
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
                        MavMissionType::MAV_MISSION_TYPE_MISSION,
                        0,
                    ));
                    self.timeouts += 1;
                    self.state = State::Idle;
                    return;
                }
                *retries += 1;
                *last_request_ns = now_ns;
                out.push(request(*peer, items.len() as u16));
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
        fn items(&self) -> &[RawItem] {
            &self.0
        }
        fn id(&self) -> u32 {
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
        let Some(Upload::Replace(items)) = done else {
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
}
