//! rtflight's wire types (architecture.md §3): every topic payload is a fixed-size
//! `#[repr(C)]` struct usable by iceoryx2 zero-copy — no heap, no pointers — that starts with
//! the common [`Header`] and carries an explicit, versioned type name, so processes built
//! separately agree on it. Each payload converts losslessly to and from the law type it
//! carries ([`Wire`]): the multi-process stack computes on exactly the bits the in-process
//! reference does.
//!
//! Service names are versioned and namespaced per vehicle: `rtflight/<vehicle>/v1/<topic>`.

#![warn(missing_docs)]

mod convert;
mod gcs;
mod restore;
mod services;
mod status;
mod supervision;
mod variant;
mod wake;

pub use convert::*;
pub use gcs::*;
pub use restore::*;
pub use services::*;
pub use status::*;
pub use supervision::*;
pub use variant::Ipc;
pub use wake::{ALARM_PRIORITY, AlarmScheduling, SchedulingError, Wake};

use iceoryx2::prelude::ZeroCopySend;
pub use rtflight_laws::named::{Named, UnknownByte};
use rtflight_laws::schedule::Topic;

/// Version of every payload layout; part of each service and type name.
pub const WIRE_VERSION: u32 = 1;

/// Common header of every sample.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, ZeroCopySend)]
#[repr(C)]
#[type_name("rtflight.v1.Header")]
pub struct Header {
    /// Per-publisher sequence number, from 0.
    pub sequence: u64,
    /// Physics step of the originating IMU sample.
    pub step: u64,
    /// Time of the originating sensor sample in the stack's clock [ns] (simulated time in
    /// lockstep, CLOCK_MONOTONIC in real-time mode), carried down the chain.
    pub origin_timestamp_ns: u64,
    /// CLOCK_MONOTONIC when the originating IMU sample was published [ns], carried down the
    /// chain so end-to-end latency is measurable at any hop.
    pub origin_wall_ns: u64,
    /// CLOCK_MONOTONIC when this sample was published [ns].
    pub publish_wall_ns: u64,
    /// Publish times along the IMU → actuator chain, as offsets from `origin_wall_ns` [ns]:
    /// estimator, attitude, mixer, actuator (0 = not yet on the path). Each stage copies its
    /// trigger's and adds its own, so the actuator sees the per-hop breakdown of every sample.
    pub chain_ns: [u32; 4],
    /// Process id of the publisher.
    pub publisher_pid: u32,
    /// Role of the publisher (`Role as u8`).
    pub publisher_role: u8,
    /// Reserved, zero.
    pub reserved: [u8; 3],
}

/// A payload type: its topic, and its lossless conversion to and from the law value.
pub trait Wire: Copy + core::fmt::Debug + ZeroCopySend + 'static {
    /// The law-level value carried.
    type Value: Copy;
    /// The topic (`None` for infrastructure services: progress, status, commands).
    const TOPIC: Option<Topic>;
    /// Service name suffix after `rtflight/<vehicle>/v1/`.
    const NAME: &'static str;
    /// How its services are built (every process opens them alike).
    const SHAPE: Shape = Shape::LATEST_VALUE;
    /// The header.
    fn header(&self) -> &Header;
    /// Builds a payload.
    fn encode(header: Header, value: &Self::Value) -> Self;
    /// Extracts the value; a byte that names no value of its enumeration is an error (the
    /// receiver counts and reports the sample, never reads a default into it).
    fn decode(&self) -> Result<Self::Value, UnknownByte>;
}

/// Implements [`Wire`] for an infrastructure payload that is its own value (status,
/// supervision, checkpoints): no topic, service `$service`, built with `$shape`. With
/// `checked`, decoding calls the payload's `check` (its enumeration bytes must name values).
macro_rules! self_valued_wire {
    ($name:ident, $service:literal, $shape:expr, checked) => {
        $crate::self_valued_wire!(@impl $name, $service, $shape, |s: &$name| s.check());
    };
    ($name:ident, $service:literal, $shape:expr) => {
        $crate::self_valued_wire!(@impl $name, $service, $shape, |_: &$name| Ok(()));
    };
    (@impl $name:ident, $service:literal, $shape:expr, $check:expr) => {
        impl $crate::Wire for $name {
            type Value = $name;
            const TOPIC: Option<rtflight_laws::schedule::Topic> = None;
            const NAME: &'static str = $service;
            const SHAPE: $crate::Shape = $shape;
            fn header(&self) -> &$crate::Header {
                &self.header
            }
            fn encode(header: $crate::Header, value: &Self) -> Self {
                Self { header, ..*value }
            }
            fn decode(&self) -> Result<Self, $crate::UnknownByte> {
                let check: fn(&Self) -> Result<(), $crate::UnknownByte> = $check;
                check(self)?;
                Ok(*self)
            }
        }
    };
}
pub(crate) use self_valued_wire;

/// Lockstep progress: the publisher finished its work for `header.step`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, ZeroCopySend)]
#[repr(C)]
#[type_name("rtflight.v1.Progress")]
pub struct Progress {
    /// Header; `step` is the completed step.
    pub header: Header,
}

impl Wire for Progress {
    type Value = ();
    const TOPIC: Option<Topic> = None;
    const NAME: &'static str = "progress";
    const SHAPE: Shape = Shape::PROGRESS;
    fn header(&self) -> &Header {
        &self.header
    }
    fn encode(header: Header, _: &()) -> Self {
        Self { header }
    }
    fn decode(&self) -> Result<(), UnknownByte> {
        Ok(())
    }
}

#[cfg(test)]
mod strict_decoding_tests;
