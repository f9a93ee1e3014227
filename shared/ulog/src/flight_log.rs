//! A whole flight log as rtflight writes it: the header and definitions section (flag bits,
//! information, the PX4-named parameters in force, every topic's format and subscription),
//! then data and logged strings. The same for `rtflight sim` and the logger process.

use crate::topics::{self, Topic};
use crate::writer::{Level, Payload, TooLong, Writer};

/// A parameter value.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Param {
    /// `float`.
    F32(f32),
    /// `int32_t`.
    I32(i32),
}

/// What the definitions section carries besides the formats.
#[derive(Debug, Clone, Default)]
pub struct Definitions<'a> {
    /// Log start [µs] (the header's timestamp).
    pub start_us: u64,
    /// Information strings (`sys_name`, `ver_sw`, …).
    pub info: Vec<(&'a str, String)>,
    /// Information numbers (`ver_data_format`, `ver_sw_release`), as `uint32_t`.
    pub info_u32: Vec<(&'a str, u32)>,
    /// Parameters by PX4 name.
    pub params: Vec<(&'a str, Param)>,
}

/// Appends the header and the definitions section, and subscribes every topic.
pub fn write_definitions(out: &mut Vec<u8>, d: &Definitions) -> Result<(), TooLong> {
    let mut w = Writer::new(out);
    w.header(d.start_us);
    w.flag_bits()?;
    for (key, value) in &d.info {
        w.info_str(key, value)?;
    }
    for (key, value) in &d.info_u32 {
        w.info_u32(key, *value)?;
    }
    for (name, value) in &d.params {
        match value {
            Param::F32(v) => w.param_f32(name, *v)?,
            Param::I32(v) => w.param_i32(name, *v)?,
        }
    }
    topics::write_formats(&mut w)?;
    topics::write_subscriptions(&mut w)
}

/// Appends a data message of `topic` from `payload`.
pub fn write_data(out: &mut Vec<u8>, topic: Topic, payload: &Payload) -> Result<(), TooLong> {
    Writer::new(out).data(topic.msg_id(), payload.bytes())
}

/// Appends a logged string.
pub fn write_text(
    out: &mut Vec<u8>,
    level: Level,
    timestamp_us: u64,
    text: &str,
) -> Result<(), TooLong> {
    Writer::new(out).logging(level, timestamp_us, text)
}

/// Turns the vehicle status stream into logged strings: mode changes, arming, failsafes and
/// the mission's end (what Flight Review lists under "Logged Messages").
#[derive(Debug, Clone, Default)]
pub struct StatusEvents {
    last: Option<rtflight_laws::stages::VehicleStatus>,
}

impl StatusEvents {
    /// Appends the strings `status` (at `timestamp_us`) gives rise to.
    pub fn observe(
        &mut self,
        out: &mut Vec<u8>,
        timestamp_us: u64,
        status: &rtflight_laws::stages::VehicleStatus,
    ) -> Result<(), TooLong> {
        let last = self.last.replace(*status);
        let was =
            |f: fn(&rtflight_laws::stages::VehicleStatus) -> bool| last.as_ref().is_some_and(f);
        if last.is_none_or(|l| l.armed != status.armed) {
            let text = if status.armed { "Armed" } else { "Disarmed" };
            write_text(out, Level::Info, timestamp_us, text)?;
        }
        if last.is_none_or(|l| l.mode != status.mode) {
            let text = format!("Flight mode: {}", status.mode.name());
            write_text(out, Level::Info, timestamp_us, &text)?;
        }
        if status.failsafe && !was(|l| l.failsafe) {
            write_text(out, Level::Warning, timestamp_us, "Failsafe activated")?;
        }
        if !status.failsafe && was(|l| l.failsafe) {
            write_text(out, Level::Info, timestamp_us, "Failsafe cleared")?;
        }
        if status.mission_completed && !was(|l| l.mission_completed) {
            write_text(out, Level::Info, timestamp_us, "Mission finished")?;
        }
        Ok(())
    }
}

/// Turns a flight's samples into log data, step by step: `rtflight sim` and the logger
/// process both run it, so their logs of the same flight are the same bytes. A topic with an
/// interval (`[logger.interval_ms]`) is logged when its sample time is at least that long
/// after the last logged one (PX4's logger does the same with wall time; the sample time
/// keeps a lockstep log deterministic). The logged messages come from every status sample.
#[derive(Debug)]
pub struct StepLogger {
    payload: Payload,
    events: StatusEvents,
    intervals_us: [u64; Topic::ALL.len()],
    last_logged_us: [Option<u64>; Topic::ALL.len()],
    /// Data messages written.
    pub messages: u64,
}

impl StepLogger {
    /// Logs topic `t` at most every `intervals_us[t as usize]` µs (0: every sample).
    pub fn new(intervals_us: [u64; Topic::ALL.len()]) -> Self {
        Self {
            payload: Payload::with_capacity(256),
            events: StatusEvents::default(),
            intervals_us,
            last_logged_us: [None; Topic::ALL.len()],
            messages: 0,
        }
    }

    /// Appends to `out` every topic `store` holds from `step`, and the logged messages its
    /// status sample gives rise to.
    pub fn step(
        &mut self,
        out: &mut Vec<u8>,
        step: u64,
        store: &rtflight_laws::sim::TopicStore,
    ) -> Result<(), TooLong> {
        for topic in Topic::ALL {
            if !topics::encode_from_store(topic, store, step, &mut self.payload) {
                continue;
            }
            let i = topic as usize;
            // Every payload starts with its `timestamp` [µs].
            let t = self
                .payload
                .bytes()
                .first_chunk::<8>()
                .map_or(0, |b| u64::from_le_bytes(*b));
            let interval = self.intervals_us[i];
            if interval > 0 && self.last_logged_us[i].is_some_and(|last| t < last + interval) {
                continue;
            }
            self.last_logged_us[i] = Some(t);
            write_data(out, topic, &self.payload)?;
            self.messages += 1;
        }
        if let Some(s) = store.status.as_ref().filter(|s| s.step == step) {
            self.events.observe(out, s.timestamp_ns / 1000, &s.value)?;
        }
        Ok(())
    }
}
