//! rtflight's MAVLink links (mavlink 0.21, common dialect, MAVLink 2 only): the addresses a
//! configuration names ([`Endpoint`]), a link that keeps itself up with heartbeats, peer
//! liveness, reconnection with a backoff and counters ([`Link`]), and the messages the stack
//! sends, built field by field ([`messages`]). The actuator's MAVLink backend, the simulator
//! bridge and the ground-station endpoint share it.

pub mod board;
pub mod gcs;
pub mod hil;
mod link;
pub mod messages;
pub mod sim;

pub use link::{Link, LinkOptions, LinkStats, Signing};
pub use mavlink;
pub use mavlink::dialects::common::MavMessage;
pub use rtflight_config::endpoint::{BAUD_RATES, Endpoint};
pub use sim::{Received, SimConnection};

#[cfg(test)]
mod tests;
