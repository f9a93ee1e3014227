//! The MAVLink messages the stack sends, built field by field. Never from `Default`: the
//! generated bitflags default to their first flag, so a default HEARTBEAT or
//! HIL_ACTUATOR_CONTROLS says ARMED (mavlink-reference.md §1.5).

use mavlink::dialects::common::{
    COMMAND_LONG_DATA, HEARTBEAT_DATA, HIL_ACTUATOR_CONTROLS_DATA, HilActuatorControlsFlags,
    MavAutopilot, MavCmd, MavMessage, MavModeFlag, MavState, MavType, RC_CHANNELS_OVERRIDE_DATA,
};

/// Our HEARTBEAT: `armed` sets the SAFETY_ARMED bit and nothing else does.
pub fn heartbeat(
    mav_type: MavType,
    autopilot: MavAutopilot,
    armed: bool,
    custom_mode: u32,
    system_status: MavState,
) -> MavMessage {
    let mut base_mode = MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED;
    if armed {
        base_mode |= MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED;
    }
    MavMessage::HEARTBEAT(HEARTBEAT_DATA {
        custom_mode,
        mavtype: mav_type,
        autopilot,
        base_mode,
        system_status,
        mavlink_version: 3,
    })
}

/// Largest number of actuator channels HIL_ACTUATOR_CONTROLS carries.
pub const HIL_CHANNELS: usize = 16;

// The configuration checks `[actuator.mavlink] channels` against the same count.
const _: () = assert!(HIL_CHANNELS == rtflight_config::MAX_OUTPUT_CHANNELS);

/// HIL_ACTUATOR_CONTROLS with PX4 SITL's conventions (`SimulatorMavlink.cpp`): motors in
/// [0, 1] (a NaN or infinite command is 0), all zero and the ARMED bit clear when disarmed,
/// `mode` = CUSTOM_MODE_ENABLED (| SAFETY_ARMED), `flags` = LOCKSTEP in lockstep, `time_usec`
/// from the sample the outputs were computed from.
pub fn hil_actuator_controls(
    time_usec: u64,
    motors: &[f32],
    armed: bool,
    lockstep: bool,
) -> MavMessage {
    let mut controls = [0.0f32; HIL_CHANNELS];
    if armed {
        for (c, m) in controls.iter_mut().zip(motors) {
            *c = if m.is_finite() {
                m.clamp(0.0, 1.0)
            } else {
                0.0
            };
        }
    }
    let mut mode = MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED;
    if armed {
        mode |= MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED;
    }
    MavMessage::HIL_ACTUATOR_CONTROLS(HIL_ACTUATOR_CONTROLS_DATA {
        time_usec,
        flags: if lockstep {
            HilActuatorControlsFlags::HIL_ACTUATOR_CONTROLS_FLAGS_LOCKSTEP
        } else {
            HilActuatorControlsFlags::empty()
        },
        controls,
        mode,
    })
}

/// Channels RC_CHANNELS_OVERRIDE carries.
pub const RC_CHANNELS: usize = 18;

/// MAV_CMD_SET_MESSAGE_INTERVAL: ask `target` to stream message `message_id` every
/// `interval_us` (−1: stop, 0: its default).
pub fn set_message_interval(
    target_system: u8,
    target_component: u8,
    message_id: u32,
    interval_us: f32,
) -> MavMessage {
    MavMessage::COMMAND_LONG(COMMAND_LONG_DATA {
        param1: message_id as f32,
        param2: interval_us,
        param3: 0.0,
        param4: 0.0,
        param5: 0.0,
        param6: 0.0,
        param7: 0.0,
        command: MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL,
        target_system,
        target_component,
        confirmation: 0,
    })
}

/// RC_CHANNELS_OVERRIDE of `pwm_us` on channels 1, 2, …; every other channel is left alone
/// (`u16::MAX` on 1–8, 0 on 9–18, the message's "ignore" values).
pub fn rc_channels_override(target_system: u8, target_component: u8, pwm_us: &[u16]) -> MavMessage {
    let mut ch = [u16::MAX; 8];
    let mut ext = [0u16; 10];
    for (i, pwm) in pwm_us.iter().take(RC_CHANNELS).enumerate() {
        if i < 8 {
            ch[i] = *pwm;
        } else {
            ext[i - 8] = *pwm;
        }
    }
    MavMessage::RC_CHANNELS_OVERRIDE(RC_CHANNELS_OVERRIDE_DATA {
        chan1_raw: ch[0],
        chan2_raw: ch[1],
        chan3_raw: ch[2],
        chan4_raw: ch[3],
        chan5_raw: ch[4],
        chan6_raw: ch[5],
        chan7_raw: ch[6],
        chan8_raw: ch[7],
        target_system,
        target_component,
        chan9_raw: ext[0],
        chan10_raw: ext[1],
        chan11_raw: ext[2],
        chan12_raw: ext[3],
        chan13_raw: ext[4],
        chan14_raw: ext[5],
        chan15_raw: ext[6],
        chan16_raw: ext[7],
        chan17_raw: ext[8],
        chan18_raw: ext[9],
    })
}

/// `true` if `message` is a HEARTBEAT that says its sender is armed.
pub fn says_armed(message: &MavMessage) -> bool {
    matches!(message, MavMessage::HEARTBEAT(h) if h.base_mode.contains(MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED))
}

#[cfg(test)]
mod tests {
    #![allow(
        clippy::float_cmp,
        reason = "the values compared are exact by construction (a zero, a copy, a decoded literal); a tolerance would hide a changed result"
    )]
    #![allow(
        clippy::panic,
        reason = "a test fails by panicking: an unwrap, expect or panic is its assertion, with the reason in the message"
    )]
    use super::*;

    fn hil(m: MavMessage) -> HIL_ACTUATOR_CONTROLS_DATA {
        match m {
            MavMessage::HIL_ACTUATOR_CONTROLS(d) => d,
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn a_default_message_would_say_armed_which_is_why_none_is_built_from_one() {
        // The trap this module exists for.
        assert!(
            HIL_ACTUATOR_CONTROLS_DATA::default()
                .mode
                .contains(MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED)
        );
        assert!(says_armed(
            &MavMessage::HEARTBEAT(HEARTBEAT_DATA::default())
        ));
    }

    #[test]
    fn a_disarmed_heartbeat_has_no_armed_bit_and_an_armed_one_has_it() {
        let disarmed = heartbeat(
            MavType::MAV_TYPE_QUADROTOR,
            MavAutopilot::MAV_AUTOPILOT_GENERIC,
            false,
            0,
            MavState::MAV_STATE_STANDBY,
        );
        assert!(!says_armed(&disarmed));
        let armed = heartbeat(
            MavType::MAV_TYPE_QUADROTOR,
            MavAutopilot::MAV_AUTOPILOT_GENERIC,
            true,
            0,
            MavState::MAV_STATE_ACTIVE,
        );
        assert!(says_armed(&armed));
    }

    #[test]
    fn disarmed_actuator_controls_are_all_zero_with_the_armed_bit_clear() {
        let d = hil(hil_actuator_controls(7, &[0.8; 4], false, true));
        assert_eq!(d.controls, [0.0; 16]);
        assert!(!d.mode.contains(MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED));
        assert!(
            d.mode
                .contains(MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED)
        );
        assert_eq!(
            d.flags,
            HilActuatorControlsFlags::HIL_ACTUATOR_CONTROLS_FLAGS_LOCKSTEP
        );
        assert_eq!(d.time_usec, 7);
    }

    #[test]
    fn armed_actuator_controls_carry_the_motors_clamped_with_nan_as_zero() {
        let d = hil(hil_actuator_controls(
            1,
            &[0.5, 1.5, -0.2, f32::NAN, 0.25],
            true,
            false,
        ));
        assert_eq!(&d.controls[..6], &[0.5, 1.0, 0.0, 0.0, 0.25, 0.0]);
        assert!(d.mode.contains(MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED));
        assert!(d.flags.is_empty(), "real time: no lockstep flag");
    }

    #[test]
    fn rc_override_sets_the_given_channels_and_leaves_the_others_alone() {
        let MavMessage::RC_CHANNELS_OVERRIDE(d) =
            rc_channels_override(1, 1, &[1100, 1200, 1300, 1400])
        else {
            panic!()
        };
        assert_eq!(
            [d.chan1_raw, d.chan2_raw, d.chan3_raw, d.chan4_raw],
            [1100, 1200, 1300, 1400]
        );
        assert_eq!(d.chan5_raw, u16::MAX, "ignored");
        assert_eq!(d.chan9_raw, 0, "ignored");
        assert_eq!((d.target_system, d.target_component), (1, 1));
    }
}
