//! An ArduPilot board as the ESC/PWM output stage (experimental; mavlink-reference.md §2.2,
//! §2.5): RC_CHANNELS_OVERRIDE drives outputs configured as RCIN passthrough. The override
//! path has no arming gate of its own and holds its last value for RC_OVERRIDE_TIME when the
//! sender dies, so before any armed value goes out the board's parameters are read over the
//! PARAM protocol and checked: every motor channel's `SERVOn_FUNCTION` must be its own RCIN
//! passthrough, `RC_OVERRIDE_TIME` must be short (and not 0, which disables overrides, or −1,
//! which never times out), and the board's GCS system id must be ours (the board ignores
//! overrides from anyone else).

use mavlink::dialects::common::{MavMessage, PARAM_REQUEST_READ_DATA, SERVO_OUTPUT_RAW_DATA};
use std::time::{Duration, Instant};

/// The GCS system id parameter, by its old and new names (ArduPilot renamed it).
pub const GCS_SYSID_PARAMS: [&str; 2] = ["SYSID_MYGCS", "MAV_GCS_SYSID"];
/// How long the board has to answer every parameter request.
pub const ANSWER_TIMEOUT: Duration = Duration::from_secs(5);
const RETRY: Duration = Duration::from_millis(500);
/// SERVO_OUTPUT_RAW's message id (for MAV_CMD_SET_MESSAGE_INTERVAL).
const SERVO_OUTPUT_RAW_ID: u32 = 36;

/// `SERVOn_FUNCTION` of RC passthrough for input n (RCIN1 = 51 … RCIN16 = 66).
pub fn rcin_function(channel_1_based: usize) -> f32 {
    50.0 + channel_1_based as f32
}

/// The outcome of the parameter check.
#[derive(Debug, Clone, PartialEq)]
pub enum Verdict {
    /// Still reading.
    Pending,
    /// The outputs are safe to drive.
    Safe,
    /// Refused: one line per bad (or missing) value.
    Refused(Vec<String>),
}

/// Reads and checks the board's parameters.
#[derive(Debug, Clone)]
pub struct BoardCheck {
    /// (name, value once read).
    params: Vec<(String, Option<f32>)>,
    motor_channels: Vec<usize>,
    our_system_id: u8,
    max_override_time_s: f64,
    started: Instant,
    last_request: Option<Instant>,
    verdict: Verdict,
}

impl BoardCheck {
    /// A check of the board for motors on output `motor_channels` (0-based), overrides sent
    /// as system `our_system_id`.
    pub fn new(motor_channels: &[usize], our_system_id: u8, max_override_time_s: f64) -> Self {
        let mut params: Vec<(String, Option<f32>)> = motor_channels
            .iter()
            .map(|c| (format!("SERVO{}_FUNCTION", c + 1), None))
            .collect();
        params.push(("RC_OVERRIDE_TIME".to_owned(), None));
        for name in GCS_SYSID_PARAMS {
            params.push((name.to_owned(), None));
        }
        Self {
            params,
            motor_channels: motor_channels.to_vec(),
            our_system_id,
            max_override_time_s,
            started: Instant::now(),
            last_request: None,
            verdict: Verdict::Pending,
        }
    }

    /// The verdict so far.
    pub fn verdict(&self) -> &Verdict {
        &self.verdict
    }

    /// `true` once the board answered any parameter: a board refused without having said
    /// anything is absent (or not talking to us), not misconfigured.
    pub fn answered(&self) -> bool {
        self.params.iter().any(|(_, v)| v.is_some())
    }

    /// The requests due now (PARAM_REQUEST_READ of every value not yet read, again every
    /// 500 ms; at the first call also the SERVO_OUTPUT_RAW stream at 50 Hz).
    pub fn requests(&mut self, target_system: u8, target_component: u8) -> Vec<MavMessage> {
        let now = Instant::now();
        if self.verdict != Verdict::Pending || self.last_request.is_some_and(|t| now - t < RETRY) {
            return Vec::new();
        }
        let first = self.last_request.is_none();
        self.last_request = Some(now);
        let mut out: Vec<MavMessage> = self
            .params
            .iter()
            .filter(|(_, v)| v.is_none())
            .map(|(name, _)| {
                MavMessage::PARAM_REQUEST_READ(PARAM_REQUEST_READ_DATA {
                    param_index: -1,
                    target_system,
                    target_component,
                    param_id: name.as_str().into(),
                })
            })
            .collect();
        if first {
            out.push(crate::messages::set_message_interval(
                target_system,
                target_component,
                SERVO_OUTPUT_RAW_ID,
                20_000.0,
            ));
        }
        out
    }

    /// Takes a message from the board (PARAM_VALUE; anything else is ignored) and updates
    /// the verdict; after [`ANSWER_TIMEOUT`] missing values are refusals.
    pub fn accept(&mut self, message: &MavMessage) {
        if let MavMessage::PARAM_VALUE(p) = message
            && let Ok(id) = p.param_id.to_str()
            && let Some((_, v)) = self.params.iter_mut().find(|(n, _)| n == id)
            && p.param_value.is_finite()
        {
            *v = Some(p.param_value);
        }
        self.judge();
    }

    /// Re-judges without a new message (a board that stays silent is refused after
    /// [`ANSWER_TIMEOUT`]).
    pub fn tick(&mut self) {
        self.judge();
    }

    fn value(&self, name: &str) -> Option<f32> {
        self.params
            .iter()
            .find(|(n, _)| n == name)
            .and_then(|(_, v)| *v)
    }

    #[allow(
        clippy::float_cmp,
        reason = "PARAM_VALUE carries ArduPilot's integer parameters as floats, exactly: 0 and the function numbers compare exactly"
    )]
    fn judge(&mut self) {
        if self.verdict != Verdict::Pending {
            return;
        }
        let gcs = GCS_SYSID_PARAMS
            .iter()
            .find_map(|n| self.value(n).map(|v| (*n, v)));
        let mut missing: Vec<&str> = self
            .params
            .iter()
            .filter(|(n, v)| v.is_none() && !GCS_SYSID_PARAMS.contains(&n.as_str()))
            .map(|(n, _)| n.as_str())
            .collect();
        if gcs.is_none() {
            missing.push("SYSID_MYGCS (or MAV_GCS_SYSID)");
        }
        if !missing.is_empty() {
            if self.started.elapsed() > ANSWER_TIMEOUT {
                self.verdict = Verdict::Refused(
                    missing
                        .iter()
                        .map(|n| format!("{n}: the board did not answer"))
                        .collect(),
                );
            }
            return;
        }
        let mut bad = Vec::new();
        for c in &self.motor_channels {
            let name = format!("SERVO{}_FUNCTION", c + 1);
            let want = rcin_function(c + 1);
            if let Some(v) = self.value(&name)
                && v != want
            {
                bad.push(format!(
                    "{name} = {v}: not RCIN{} passthrough ({want}), so the override does not reach the output",
                    c + 1
                ));
            }
        }
        if let Some(t) = self.value("RC_OVERRIDE_TIME") {
            let t = f64::from(t);
            if t == 0.0 {
                bad.push("RC_OVERRIDE_TIME = 0: overrides are disabled".to_owned());
            } else if t < 0.0 {
                bad.push(format!(
                    "RC_OVERRIDE_TIME = {t}: overrides never time out, the outputs would hold their last value forever if this process died"
                ));
            } else if t > self.max_override_time_s {
                bad.push(format!(
                    "RC_OVERRIDE_TIME = {t} s: the outputs would hold their last value that long if this process died (at most {} s is safe)",
                    self.max_override_time_s
                ));
            }
        }
        if let Some((name, v)) = gcs
            && v != f32::from(self.our_system_id)
        {
            bad.push(format!(
                "{name} = {v}: not our system id {}, so the board ignores our overrides",
                self.our_system_id
            ));
        }
        self.verdict = if bad.is_empty() {
            Verdict::Safe
        } else {
            Verdict::Refused(bad)
        };
    }
}

/// Output `channel` (0-based) of SERVO_OUTPUT_RAW (0 past 16).
pub fn servo_raw(s: &SERVO_OUTPUT_RAW_DATA, channel: usize) -> u16 {
    [
        s.servo1_raw,
        s.servo2_raw,
        s.servo3_raw,
        s.servo4_raw,
        s.servo5_raw,
        s.servo6_raw,
        s.servo7_raw,
        s.servo8_raw,
        s.servo9_raw,
        s.servo10_raw,
        s.servo11_raw,
        s.servo12_raw,
        s.servo13_raw,
        s.servo14_raw,
        s.servo15_raw,
        s.servo16_raw,
    ]
    .get(channel)
    .copied()
    .unwrap_or(0)
}

#[cfg(test)]
mod tests {
    #![allow(
        clippy::unwrap_used,
        clippy::panic,
        reason = "a test fails by panicking: an unwrap, expect or panic is its assertion, with the reason in the message"
    )]
    use super::*;
    use mavlink::dialects::common::{MavParamType, PARAM_VALUE_DATA};

    fn value(name: &str, v: f32) -> MavMessage {
        MavMessage::PARAM_VALUE(PARAM_VALUE_DATA {
            param_value: v,
            param_count: 1,
            param_index: 0,
            param_id: name.into(),
            param_type: MavParamType::MAV_PARAM_TYPE_REAL32,
        })
    }

    fn answered(check: &mut BoardCheck, values: &[(&str, f32)]) -> Verdict {
        for (n, v) in values {
            check.accept(&value(n, *v));
        }
        check.verdict().clone()
    }

    #[test]
    fn a_board_with_passthrough_outputs_a_short_override_time_and_our_sysid_is_safe() {
        let mut c = BoardCheck::new(&[0, 1, 2, 3], 1, 0.5);
        let requests = c.requests(1, 1);
        assert_eq!(requests.len(), 4 + 1 + 2 + 1, "{requests:?}");
        assert!(c.requests(1, 1).is_empty(), "no retry before 500 ms");
        let v = answered(
            &mut c,
            &[
                ("SERVO1_FUNCTION", 51.0),
                ("SERVO2_FUNCTION", 52.0),
                ("SERVO3_FUNCTION", 53.0),
                ("SERVO4_FUNCTION", 54.0),
                ("RC_OVERRIDE_TIME", 0.3),
            ],
        );
        assert_eq!(v, Verdict::Pending, "the GCS id is not read yet");
        assert_eq!(answered(&mut c, &[("MAV_GCS_SYSID", 1.0)]), Verdict::Safe);
    }

    #[test]
    fn every_unsafe_value_is_named() {
        let mut c = BoardCheck::new(&[0, 1, 2, 3], 1, 0.5);
        let v = answered(
            &mut c,
            &[
                ("SERVO1_FUNCTION", 33.0),
                ("SERVO2_FUNCTION", 52.0),
                ("SERVO3_FUNCTION", 53.0),
                ("SERVO4_FUNCTION", 1.0),
                ("RC_OVERRIDE_TIME", 3.0),
                ("SYSID_MYGCS", 255.0),
            ],
        );
        let Verdict::Refused(why) = v else {
            panic!("{v:?}")
        };
        assert_eq!(why.len(), 4, "{why:?}");
        assert!(why[0].starts_with("SERVO1_FUNCTION = 33") && why[0].contains("RCIN1"));
        assert!(why[1].starts_with("SERVO4_FUNCTION = 1"));
        assert!(why[2].starts_with("RC_OVERRIDE_TIME = 3 s"));
        assert!(why[3].starts_with("SYSID_MYGCS = 255") && why[3].contains("ignores"));
        for (t, want) in [(0.0, "disabled"), (-1.0, "never time out")] {
            let mut c = BoardCheck::new(&[0], 1, 0.5);
            let v = answered(
                &mut c,
                &[
                    ("SERVO1_FUNCTION", 51.0),
                    ("RC_OVERRIDE_TIME", t),
                    ("SYSID_MYGCS", 1.0),
                ],
            );
            assert!(
                matches!(&v, Verdict::Refused(w) if w[0].contains(want)),
                "{v:?}"
            );
        }
    }

    #[test]
    fn a_board_that_does_not_answer_is_refused_naming_what_is_missing() {
        let mut c = BoardCheck::new(&[0, 1], 1, 0.5);
        c.started -= ANSWER_TIMEOUT + Duration::from_millis(1);
        let v = answered(&mut c, &[("SERVO1_FUNCTION", 51.0)]);
        let Verdict::Refused(why) = v else {
            panic!("{v:?}")
        };
        assert_eq!(
            why,
            vec![
                "SERVO2_FUNCTION: the board did not answer",
                "RC_OVERRIDE_TIME: the board did not answer",
                "SYSID_MYGCS (or MAV_GCS_SYSID): the board did not answer",
            ]
        );
        // It said something: misconfigured, not absent.
        assert!(c.answered());
        let mut silent = BoardCheck::new(&[0], 1, 0.5);
        silent.started -= ANSWER_TIMEOUT + Duration::from_millis(1);
        silent.tick();
        assert!(matches!(silent.verdict(), Verdict::Refused(_)));
        assert!(!silent.answered(), "a board that said nothing is absent");
        // Random names and values never panic the check.
        let mut seed = 0x2545_f491u32;
        let mut next = || {
            seed ^= seed << 13;
            seed ^= seed >> 17;
            seed ^= seed << 5;
            seed
        };
        let mut random = BoardCheck::new(&[0, 1, 2, 3], 1, 0.5);
        for _ in 0..5000 {
            let names = ["SERVO1_FUNCTION", "RC_OVERRIDE_TIME", "SYSID_MYGCS", "X"];
            let name = names[(next() % 4) as usize];
            random.accept(&value(name, f32::from_bits(next())));
        }
        // Foreign and garbage values change nothing.
        let mut c = BoardCheck::new(&[0], 1, 0.5);
        c.accept(&value("SERVO1_FUNCTION", f32::NAN));
        c.accept(&value("SOMETHING_ELSE", 1.0));
        assert_eq!(c.verdict(), &Verdict::Pending);
    }
}
