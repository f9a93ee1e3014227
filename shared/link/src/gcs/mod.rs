//! The ground-station endpoint's protocol logic (mavlink-reference.md §3–4), without I/O:
//! telemetry and its rates, the command protocol with retries recognised, and the mission
//! protocol. `rtflight-gcs` wires it to the links and to the stack's topics.

#![allow(
    deprecated,
    reason = "the protocol must still answer the legacy messages and frames (MISSION_REQUEST, the non-INT frames, REQUEST_AUTOPILOT_CAPABILITIES) that deployed ground stations send"
)]

pub mod commands;
pub mod mission;
pub mod offboard;
pub mod telemetry;
