//! rtflight's MAVLink links (mavlink 0.21, common dialect, MAVLink 2 only): the addresses a
//! configuration names ([`Endpoint`]), a link that keeps itself up with heartbeats, peer
//! liveness, reconnection with a backoff and counters ([`Link`]), and the messages the stack
//! sends, built field by field ([`messages`]), an autopilot board's sensor stream
//! ([`sensor_stream`]) and its clock ([`timesync`]). The actuator's MAVLink backend, the
//! simulator bridge, the board source and the ground-station endpoint share it.

pub mod board;
pub mod gcs;
pub mod hil;
mod link;
pub mod messages;
pub mod outputs;
pub mod sensor_checks;
pub mod sensor_stream;
pub mod sim;
pub mod timesync;

pub use link::{Link, LinkOptions, LinkStats, Signing};
pub use mavlink;
pub use mavlink::dialects::common::MavMessage;
pub use rtflight_config::endpoint::{BAUD_RATES, Endpoint};
pub use sim::{Received, SimConnection};

#[cfg(test)]
mod tests;
