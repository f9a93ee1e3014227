#![allow(
    clippy::float_cmp,
    reason = "a value parsed from a literal equals that literal exactly (parsing rounds correctly); a tolerance would hide a changed default or a lost digit"
)]
use super::*;

fn parse(text: &str) -> Result<Config, ConfigError> {
    Config::parse(text, "test.toml")
}

#[test]
fn embedded_default_is_valid_and_carries_the_x500_values() {
    let c = Config::embedded_default().unwrap();
    assert_eq!(c.vehicle.name, "x500");
    assert_eq!(c.position.MPC_THR_HOVER, 0.60);
    assert_eq!(c.mixer.rotors.len(), 4);
    assert_eq!(c.schedule().unwrap().rates().local_position_hz, 100);
    let m = default_mission().unwrap();
    c.stack_params(&m).unwrap();
}

#[test]
fn an_empty_file_gives_the_embedded_defaults_px4_s_with_the_x500_airframe() {
    let c = parse("").unwrap();
    assert_eq!(c.position.MPC_XY_P, 0.95);
    assert_eq!(c.position.MPC_THR_HOVER, 0.60, "the x500's, not PX4's 0.5");
    assert_eq!(c.attitude.MC_ROLL_P, 4.0);
    assert_eq!(c.rate.MC_YAWRATE_I, 0.1);
    assert_eq!(c.commander.NAV_ACC_RAD, 2.0);
    // Along the chain each consumer sits above its producer, in a minimal file too.
    let priority = |r| c.placement(r).priority;
    assert!(priority(Role::Estimator) < priority(Role::Attitude));
    assert!(priority(Role::Attitude) < priority(Role::Mixer));
    assert!(priority(Role::Mixer) < priority(Role::Actuator));
    assert!(priority(Role::Actuator) < priority(Role::Plant));
    assert_eq!(
        Config {
            file: DEFAULT_CONFIG_NAME.to_owned(),
            ..c
        },
        Config::embedded_default().unwrap()
    );
}

#[test]
fn printing_an_empty_file_prints_the_embedded_default_every_key_included() {
    let empty = parse("").unwrap().to_toml();
    let default = Config::embedded_default().unwrap().to_toml();
    if empty != default {
        let first = empty
            .lines()
            .zip(default.lines())
            .find(|(a, b)| a != b)
            .map_or_else(String::new, |(a, b)| {
                format!("{a:?} (empty file) against {b:?}")
            });
        panic!("the code's defaults and config/default.toml disagree: {first}");
    }
    // Every key of every declared section is printed.
    for (section, keys) in [
        ("position", PositionSection::PARAMS),
        ("rate", RateSection::PARAMS),
        ("actuator.mavlink", ActuatorMavlinkSection::PARAMS),
        ("runtime.mixer", RoleSection::PARAMS),
    ] {
        let at = default
            .find(&format!("[{section}]\n"))
            .unwrap_or_else(|| panic!("[{section}] missing"));
        let body = default[at..].split("\n\n").next().unwrap();
        for k in keys {
            assert!(
                body.contains(&format!("\n{} = ", k.name)),
                "[{section}] {}",
                k.name
            );
        }
    }
    assert!(default.contains("CA_ROTOR3_KM = -0.05\n"), "{default}");
}

#[test]
fn a_printed_configuration_reads_back_as_the_same_configuration() {
    let text = "[vehicle]\nname = \"two\"\n[position]\ntrajectory = \"v1.6.5\"\nMPC_XY_P = 0.5\n\
                [runtime.mixer]\npriority = 75\ncore = -1\n[logger.interval_ms]\nvehicle_attitude = 20\n\
                [gcs]\nlink_1 = \"\"\naccept_system_ids = \"7, 8\"\n[actuator.mavlink]\nchannels = \"4,3,2,1\"\n";
    let c = parse(text).unwrap();
    let printed = c.to_toml();
    let back = parse(&printed).unwrap();
    assert_eq!(back, c, "{printed}");
    assert!(printed.contains("link_1 = \"\"\n"), "{printed}");
    assert!(
        printed.contains("accept_system_ids = \"7,8\"\n"),
        "{printed}"
    );
    assert!(
        printed.contains("[runtime.mixer]\ncore = -1\npriority = 75\n"),
        "{printed}"
    );
    assert!(
        printed.contains("[logger.interval_ms]\nvehicle_attitude = 20\n"),
        "{printed}"
    );
}

#[test]
fn unknown_key_is_an_error_naming_file_section_and_key_with_a_suggestion() {
    let e = parse("[position]\nMPC_XY_PP = 1.0\n").unwrap_err();
    assert_eq!(
        e.to_string(),
        "test.toml: [position] MPC_XY_PP is not a known key (did you mean MPC_XY_P?)"
    );
}

#[test]
fn unknown_section_is_an_error() {
    let e = parse("[positon]\nMPC_XY_P = 1.0\n").unwrap_err();
    assert!(
        e.to_string()
            .starts_with("test.toml: [positon] is not a known section"),
        "{e}"
    );
}

#[test]
fn out_of_range_and_wrong_type_name_the_key_and_reason() {
    let e = parse("[position]\nMPC_XY_P = 3.5\n").unwrap_err();
    assert_eq!(
        e.to_string(),
        "test.toml: [position] MPC_XY_P = 3.5 is outside [0, 2]"
    );
    // A SCHED_FIFO priority beyond Linux's 1-99.
    let e = parse("[runtime]\nlockstep_priority = 100\n").unwrap_err();
    assert_eq!(
        e.to_string(),
        "test.toml: [runtime] lockstep_priority = 100 is outside [0, 99]"
    );
    let e = parse("[position]\nMPC_XY_P = \"fast\"\n").unwrap_err();
    assert_eq!(
        e.to_string(),
        "test.toml: [position] MPC_XY_P must be a number, not string"
    );
    let e = parse("[schedule]\nphysics_hz = 800.5\n").unwrap_err();
    assert_eq!(
        e.to_string(),
        "test.toml: [schedule] physics_hz must be an integer, not float"
    );
    let e = parse("[plant]\nnoise = \"yes\"\n").unwrap_err();
    assert!(
        e.to_string()
            .contains("[plant] noise must be true or false"),
        "{e}"
    );
    let e = parse("[attitude]\nMC_ROLL_P = nan\n").unwrap_err();
    assert!(
        e.to_string()
            .contains("MC_ROLL_P = NaN must be a finite number"),
        "{e}"
    );
}

#[test]
fn cross_field_checks_name_the_key() {
    let e = parse("[position]\nMPC_THR_MIN = 0.9\nMPC_THR_MAX = 0.5\n").unwrap_err();
    assert!(
        e.to_string()
            .contains("[position] MPC_THR_MIN = 0.9 must be below MPC_THR_MAX = 0.5"),
        "{e}"
    );
    let e = parse("[vehicle]\nname = \"My Drone\"\n").unwrap_err();
    assert!(e.to_string().contains("[vehicle] name"), "{e}");
    let e = parse("[schedule]\ngps_hz = 7\n").unwrap_err();
    assert!(
        e.to_string()
            .contains("[schedule] gps_hz = 7 Hz must divide the physics rate 800 Hz"),
        "{e}"
    );
    let e = parse("[position]\nattitude_setpoint = \"magic\"\n").unwrap_err();
    assert!(
        e.to_string().contains("[position] attitude_setpoint"),
        "{e}"
    );
    let e = parse("[plant]\nmodel = \"f450\"\n").unwrap_err();
    assert!(e.to_string().contains("[plant] model"), "{e}");
}

#[test]
fn rotor_geometry_errors_name_the_rotor_key() {
    let e = parse("[mixer]\nCA_ROTOR_COUNT = 2\nCA_ROTOR2_PX = 1.0\n").unwrap_err();
    assert_eq!(
        e.to_string(),
        "test.toml: [mixer] CA_ROTOR2_PX refers to rotor 2, but CA_ROTOR_COUNT = 2"
    );
    let e = parse("[mixer]\nCA_ROTOR0_QX = 1.0\n").unwrap_err();
    assert!(
        e.to_string()
            .contains("[mixer] CA_ROTOR0_QX is not a known key"),
        "{e}"
    );
    let e = parse("[mixer]\nCA_ROTOR_COUNT = 0\n").unwrap_err();
    assert!(
        e.to_string()
            .contains("[mixer] CA_ROTOR_COUNT = 0 is outside [1, 16]"),
        "{e}"
    );
    // Four rotors all at the centre: no roll, pitch or yaw authority.
    let e = parse("[mixer]\nCA_ROTOR_COUNT = 4\n").unwrap_err();
    assert!(
        e.to_string()
            .starts_with("test.toml: [mixer] effectiveness matrix is singular"),
        "{e}"
    );
}

#[test]
fn a_hexacopter_layout_from_config_builds() {
    let mut text = String::from("[mixer]\nCA_ROTOR_COUNT = 6\n");
    for i in 0..6 {
        let a = (30.0 + 60.0 * f64::from(i)).to_radians();
        let km = if i % 2 == 0 { 0.05 } else { -0.05 };
        text += &format!(
            "CA_ROTOR{i}_PX = {}\nCA_ROTOR{i}_PY = {}\nCA_ROTOR{i}_KM = {km}\n",
            0.25 * a.cos(),
            0.25 * a.sin()
        );
    }
    text += "[plant]\nrotors_from_mixer = true\n";
    let c = parse(&text).unwrap();
    assert_eq!(c.vehicle_model().unwrap().rotor_count, 6);
    assert_eq!(c.geometry().unwrap().rotors().len(), 6);
}

#[test]
fn runtime_placement_is_read_and_validated() {
    let c =
        parse("[runtime.attitude]\ncore = 1\npriority = 90\n[runtime.plant]\ncore = -1\n").unwrap();
    assert_eq!(
        c.placement(Role::Attitude),
        Placement {
            core: Some(1),
            priority: 90,
            busy_poll: false
        }
    );
    assert_eq!(c.placement(Role::Plant).core, None);
    let e = parse("[runtime.attitude]\npriority = 120\n").unwrap_err();
    assert!(e.to_string().contains("[runtime.attitude] priority"), "{e}");
    let e = parse("[runtime]\nmlock = true\n").unwrap_err();
    assert!(
        e.to_string().contains("[runtime] mlock is not a known key"),
        "{e}"
    );
}

#[test]
fn toml_syntax_errors_name_the_file() {
    let e = parse("[position\nMPC_XY_P = 1").unwrap_err();
    assert!(
        e.to_string().starts_with("test.toml: is not valid TOML"),
        "{e}"
    );
}

#[test]
fn degrees_are_converted_once_at_the_boundary() {
    let c =
        parse("[position]\nMPC_TILTMAX_AIR = 30.0\n[attitude]\nMC_YAWRATE_MAX = 90.0\n").unwrap();
    let m = default_mission().unwrap();
    let p = c.stack_params(&m).unwrap();
    assert!((p.position.mission.tilt_max_air - 30f32.to_radians()).abs() < 1e-7);
    assert!((p.attitude.attitude.rate_limit.z - 90f32.to_radians()).abs() < 1e-7);
}

mod missions {
    use super::*;

    fn mission(text: &str) -> Result<MissionFile, ConfigError> {
        parse_mission(text, "m.toml")
    }

    #[test]
    fn the_shipped_missions_parse() {
        for file in ["paper.toml", "survey.toml", "patrol.toml"] {
            let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
                .join("../../config/missions")
                .join(file);
            let m = load_mission(&path).unwrap();
            assert!(m.mission.len() >= 4, "{file}");
        }
        assert_eq!(default_mission().unwrap().name, "survey");
    }

    #[test]
    fn the_patrol_parses_into_its_vocabulary() {
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../../config/missions/patrol.toml");
        let m = load_mission(&path).unwrap();
        let kinds: Vec<ItemKind> = m.mission.items().iter().map(|i| i.kind).collect();
        use ItemKind::*;
        assert_eq!(
            kinds,
            [
                Takeoff,
                ChangeSpeed,
                Waypoint,
                Waypoint,
                Jump,
                Yaw,
                Delay,
                ChangeSpeed,
                Waypoint,
                Land
            ]
        );
        let items = m.mission.items();
        assert_eq!(items[1].cruise_speed, 3.0);
        assert_eq!((items[4].jump_target, items[4].repeat), (2, 1));
        assert_eq!(items[5].yaw, 90f32.to_radians());
        assert!(!items[5].relative_yaw);
        assert_eq!(items[6].hold_time, 2.0);
        assert!(items[7].cruise_speed.is_nan());
    }

    #[test]
    fn items_parse_into_mission_items() {
        let m = mission(
            "[[item]]\ntype = \"takeoff\"\naltitude = 5\n\
             [[item]]\ntype = \"waypoint\"\nlat = 47.1\nlon = 8.2\naltitude = 6\nyaw_deg = 90\nhold_time = 2\n\
             [[item]]\ntype = \"loiter\"\ntime = 3\n[[item]]\ntype = \"land\"\n",
        )
        .unwrap();
        let items = m.mission.items();
        assert_eq!(items[0].kind, ItemKind::Takeoff);
        assert_eq!(
            items[1].horizontal,
            rtflight_laws::mission::Horizontal::Global {
                lat: 47.1,
                lon: 8.2
            }
        );
        assert!((items[1].yaw - core::f32::consts::FRAC_PI_2).abs() < 1e-6);
        assert_eq!(items[1].hold_time, 2.0);
        assert_eq!(items[2].hold_time, 3.0);
        assert_eq!(items[3].kind, ItemKind::Land);
    }

    use rtflight_laws::mission::ItemKind;

    #[test]
    fn errors_name_the_item_and_field() {
        let e = mission("[[item]]\ntype = \"waypoint\"\nlat = 95.0\nlon = 8.0\naltitude = 5\n")
            .unwrap_err();
        assert_eq!(
            e.to_string(),
            "m.toml: item 1 field `lat`: 95 is outside [-90, 90]"
        );
        let e =
            mission("[[item]]\ntype = \"takeoff\"\naltitude = 5\n[[item]]\ntype = \"waypont\"\n")
                .unwrap_err();
        assert_eq!(
            e.to_string(),
            "m.toml: item 2 field `type` = \"waypont\" is not one of takeoff, waypoint, loiter, loiter_unlimited, loiter_turns, delay, condition_delay, yaw, speed, jump, set_home, land, return (did you mean waypoint?)"
        );
        let e = mission("[[item]]\ntype = \"waypoint\"\nlat = 47.0\naltitude = 5\n").unwrap_err();
        assert_eq!(
            e.to_string(),
            "m.toml: item 1 field `lon` is missing (lat needs lon)"
        );
        let e = mission("[[item]]\ntype = \"waypoint\"\nnorth = 1\neast = 1\naltitud = 5\n")
            .unwrap_err();
        assert!(
            e.to_string()
                .starts_with("m.toml: item 1 field `altitud` is not a known field"),
            "{e}"
        );
        let e = mission("[[item]]\ntype = \"loiter\"\n").unwrap_err();
        assert_eq!(
            e.to_string(),
            "m.toml: item 1 field `time` is missing (a loiter item needs a time)"
        );
        let e = mission(
            "[[item]]\ntype = \"land\"\n[[item]]\ntype = \"waypoint\"\nnorth = 1\neast = 1\n",
        )
        .unwrap_err();
        assert_eq!(
            e.to_string(),
            "m.toml: item 1 field `type`: a land or return item must be the last navigation item (only speed, jump, home and payload items may follow it)"
        );
        // The new kinds' own fields, and what they need.
        let e = mission("[[item]]\ntype = \"jump\"\nto = 1\n").unwrap_err();
        assert_eq!(
            e.to_string(),
            "m.toml: item 1 field `repeat` is missing (a jump item needs `to`, the item number, and `repeat`)"
        );
        let e = mission("[[item]]\ntype = \"takeoff\"\naltitude = 5\n[[item]]\ntype = \"jump\"\nto = 2\nrepeat = 1\n")
            .unwrap_err();
        assert_eq!(
            e.to_string(),
            "m.toml: item 2 field `jump_target`: jumps to item 2 (0-based 1), which is itself or not in the mission"
        );
        let e =
            mission("[[item]]\ntype = \"waypoint\"\nnorth = 1\neast = 1\nspeed = 3\n").unwrap_err();
        assert_eq!(
            e.to_string(),
            "m.toml: item 1 field `speed` is only for speed items"
        );
        let e = mission("[[item]]\ntype = \"delay\"\n").unwrap_err();
        assert_eq!(
            e.to_string(),
            "m.toml: item 1 field `time` is missing (a delay item needs a time)"
        );
        let e = mission("[[item]]\ntype = \"yaw\"\n").unwrap_err();
        assert!(e.to_string().contains("field `yaw_deg` is missing"), "{e}");
        let e = mission("[[item]]\ntype = \"payload\"\n").unwrap_err();
        assert!(e.to_string().contains("is not one of"), "{e}");
        let e = mission("name = \"x\"\n").unwrap_err();
        assert_eq!(e.to_string(), "m.toml: has no [[item]] entries");
        let e = mission("[[item]]\ntype = \"waypoint\"\nnorth = \"one\"\neast = 1\n").unwrap_err();
        assert_eq!(
            e.to_string(),
            "m.toml: item 1 field `north` must be a number, not string"
        );
    }
}

#[test]
fn runtime_supervision_is_read_with_defaults_per_role() {
    use crate::runtime::{MIN_HANG_TIMEOUT_MS, RestartPolicy};
    let c = parse(
        "[runtime.position]\nrestart = \"always\"\nmax_restarts = 3\nrestart_window_s = 2.5\nrestart_backoff_ms = 20\nhang_timeout_ms = 120\nwarm_restart = false\nspare = false\n",
    )
    .unwrap();
    let p = c.supervision(Role::Position);
    assert_eq!(p.restart, RestartPolicy::Always);
    assert_eq!(p.max_restarts, 3);
    assert_eq!(p.restart_window_ms, 2500);
    assert_eq!(p.restart_backoff_ms, 20);
    assert_eq!(p.hang_timeout_ms, 120);
    assert!(!p.warm_restart && !p.spare);
    assert_eq!(p.hang_timeout_ns(1_250_000), 120_000_000);
    // Defaults: on-failure with a spare for the control roles, never for the plant.
    let a = c.supervision(Role::Attitude);
    assert_eq!(a.restart, RestartPolicy::OnFailure);
    assert!(a.warm_restart && a.spare);
    assert_eq!(c.supervision(Role::Plant).restart, RestartPolicy::Never);
    assert!(!c.supervision(Role::Plant).spare);
    // No active standby unless asked for.
    assert!(
        Role::ALL
            .iter()
            .all(|r| c.supervision(*r).standby == crate::Standby::Off)
    );
    assert!(!c.any_active_standby());
    let s = parse("[runtime.actuator]\nstandby = \"active\"\n").unwrap();
    assert_eq!(
        s.supervision(Role::Actuator).standby,
        crate::Standby::Active
    );
    assert_eq!(s.supervision(Role::Mixer).standby, crate::Standby::Off);
    assert!(s.any_active_standby());
    // The automatic hang timeout: five periods, at least the floor.
    assert_eq!(
        a.hang_timeout_ns(1_250_000),
        u64::from(MIN_HANG_TIMEOUT_MS) * 1_000_000
    );
    assert_eq!(a.hang_timeout_ns(50_000_000), 250_000_000);
}

#[test]
fn bad_supervision_settings_name_the_key_and_reason() {
    for (text, expected) in [
        (
            "[runtime.position]\nrestart = \"sometimes\"\n",
            "[runtime.position] restart = \"sometimes\" is not \"never\", \"on-failure\" or \"always\"",
        ),
        (
            "[runtime.plant]\nrestart = \"on-failure\"\n",
            "[runtime.plant] restart = \"on-failure\": the plant is the simulated world and is never restarted",
        ),
        ("[runtime.plant]\nspare = true\n", "[runtime.plant] spare"),
        (
            "[runtime.mixer]\nrestart_window_s = 0\n",
            "[runtime.mixer] restart_window_s = 0 is outside [0.1, 3600]",
        ),
        (
            "[runtime.mixer]\nhang_timeout_ms = -5\n",
            "[runtime.mixer] hang_timeout_ms = -5 is outside [0, 600000]",
        ),
        (
            "[runtime.mixer]\nwarm_restart = \"yes\"\n",
            "[runtime.mixer] warm_restart must be true or false (or 0/1), not \"yes\"",
        ),
        (
            "[runtime.mixer]\nrestarts = 1\n",
            "[runtime.mixer] restarts is not a known key (did you mean restart?)",
        ),
        (
            "[plant]\nesc_on_timeout = \"brake\"\n",
            "[plant] esc_on_timeout = \"brake\" is not \"stop\" or \"hold\"",
        ),
        (
            "[runtime.mixer]\nstandby = \"hot\"\n",
            "[runtime.mixer] standby = \"hot\" is not \"off\" or \"active\"",
        ),
        (
            "[runtime.plant]\nspare = false\nstandby = \"active\"\n",
            "[runtime.plant] standby = \"active\": the plant is the simulated world; it has no standby",
        ),
        (
            "[runtime.mixer]\nstandbys = \"active\"\n",
            "[runtime.mixer] standbys is not a known key (did you mean standby?)",
        ),
    ] {
        let e = parse(text).unwrap_err().to_string();
        assert!(e.contains(expected), "{text}: {e}");
    }
}

#[test]
fn the_esc_signal_timeout_becomes_physics_steps() {
    let c = parse("[plant]\nesc_timeout_ms = 50\nesc_on_timeout = \"hold\"\n").unwrap();
    let mission = crate::default_mission().unwrap().mission;
    let p = c.stack_params(&mission.into()).unwrap();
    assert_eq!(p.plant.esc_timeout.steps, 40);
    assert!(p.plant.esc_timeout.hold);
    let d = parse("").unwrap().stack_params(&mission.into()).unwrap();
    assert_eq!(d.plant.esc_timeout.steps, 80, "100 ms at 800 Hz by default");
    assert!(!d.plant.esc_timeout.hold, "real ESCs stop by default");
}

#[test]
fn the_mavlink_output_backend_is_read_and_validated() {
    assert_eq!(parse("").unwrap().output_link().unwrap(), None, "sim");
    let c = parse(
        "[actuator]\nbackend = \"mavlink\"\n[actuator.mavlink]\nurl = \"serial:/dev/ttyUSB0:921600\"\nchannels = \"3,4,1,2\"\nmirror = true\n",
    )
    .unwrap();
    let link = c.output_link().unwrap().unwrap();
    assert_eq!(link.endpoint.to_string(), "serial:/dev/ttyUSB0:921600");
    assert_eq!(link.channels, vec![2, 3, 0, 1], "0-based");
    assert!(link.mirror);
    assert_eq!((link.system_id, link.component_id), (1, 140));
    assert_eq!(link.protocol, OutputProtocol::Hil);
    // 0 (the default) is by protocol: hil the vehicle's own id, rc-override the ground
    // station id an ArduPilot board obeys out of the box; a given id is kept.
    let id = |text: &str| {
        parse(&format!("[actuator]\nbackend = \"mavlink\"\n{text}"))
            .unwrap()
            .output_link()
            .unwrap()
            .unwrap()
            .system_id
    };
    assert_eq!(id("[gcs]\nMAV_SYS_ID = 7\n"), 7);
    assert_eq!(id("[actuator.mavlink]\nprotocol = \"rc-override\"\n"), 255);
    assert_eq!(
        id("[actuator.mavlink]\nprotocol = \"rc-override\"\nsystem_id = 200\n"),
        200
    );
    assert_eq!(id("[actuator.mavlink]\nsystem_id = 3\n"), 3);
    let c = parse(
        "[actuator]\nbackend = \"mavlink\"\n[actuator.mavlink]\nprotocol = \"rc-override\"\nsystem_id = 255\ntarget_system = 7\n",
    )
    .unwrap();
    assert_eq!(
        c.output_link().unwrap().unwrap().protocol,
        OutputProtocol::RcOverride {
            target_system: 7,
            target_component: 1,
            rate_hz: 50,
            max_override_time_s: 0.5
        }
    );
    for (text, why) in [
        ("[actuator]\nbackend = \"pwm\"\n", "[actuator] backend"),
        (
            "[actuator]\nbackend = \"mavlink\"\n[actuator.mavlink]\nprotocol = \"dshot\"\n",
            "= \"dshot\" is not \"hil\" or \"rc-override\"",
        ),
        (
            "[actuator]\nbackend = \"mavlink\"\n[actuator.mavlink]\nurl = \"udp:1.2.3.4:5\"\n",
            "unknown scheme \"udp\"",
        ),
        (
            "[actuator]\nbackend = \"mavlink\"\n[actuator.mavlink]\nchannels = \"1,2,3\"\n",
            "names 3 channels for 4 motors",
        ),
        (
            "[actuator]\nbackend = \"mavlink\"\n[actuator.mavlink]\nchannels = \"1,2,3,3\"\n",
            "names a channel twice",
        ),
        (
            "[actuator]\nbackend = \"mavlink\"\n[actuator.mavlink]\nchannels = \"1,2,3,17\"\n",
            "[actuator.mavlink] channels = \"1,2,3,17\": \"17\" is not a whole number from 1 to 16",
        ),
        (
            "[actuator]\nbackend = \"mavlink\"\n[actuator.mavlink]\nsystem_id = 256\n",
            "[actuator.mavlink] system_id",
        ),
        (
            "[actuator.mavlink]\nbaud = 9600\n",
            "baud is not a known key",
        ),
        (
            "[actuator]\nmavlink = 3\n",
            "[actuator.mavlink] must be a table",
        ),
    ] {
        let e = parse(text).unwrap_err().to_string();
        assert!(e.contains(why), "{text}: {e}");
    }
}

mod px4_params {
    use super::*;

    #[test]
    fn names_are_px4_unique_short_and_sorted() {
        let c = Config::embedded_default().unwrap();
        let params = c.px4_params();
        assert!(params.len() > 90, "{}", params.len());
        for p in &params {
            assert!(
                p.name.len() <= 16,
                "{} is longer than PARAM_VALUE's 16",
                p.name
            );
            assert!(
                !p.name.chars().any(|ch| ch.is_ascii_lowercase()),
                "{}",
                p.name
            );
        }
        for pair in params.windows(2) {
            assert!(
                pair[0].name < pair[1].name,
                "{} / {}",
                pair[0].name,
                pair[1].name
            );
        }
        let find = |name: &str| params.iter().find(|p| p.name == name).copied().unwrap();
        assert_eq!(
            find("MPC_THR_HOVER"),
            Px4Param {
                name: "MPC_THR_HOVER",
                section: "position",
                value: ParamNumber::Real(0.60)
            }
        );
        assert_eq!(find("MPC_USE_HTE").value, ParamNumber::Int(1));
        assert_eq!(find("EKF2_PREDICT_US").value, ParamNumber::Int(10_000));
        assert_eq!(find("MC_AIRMODE").section, "mixer");
        assert_eq!(find("MAV_SYS_ID").section, "gcs");
        assert!(
            params
                .iter()
                .all(|p| p.name != "physics_hz" && p.name != "seed")
        );
    }

    #[test]
    fn sections_list_their_number_parameters_in_order() {
        let p = PlantSection::default();
        let names: Vec<&str> = p.param_numbers().iter().map(|(n, _)| *n).collect();
        // model (String) and seed (u64) are not numbers.
        assert_eq!(
            &names[..4],
            [
                "rotors_from_mixer",
                "initial_yaw_deg",
                "home_lat",
                "home_lon"
            ]
        );
        assert!(!names.contains(&"model") && !names.contains(&"seed"));
        assert_eq!(
            p.param_numbers()[2].1,
            ParamNumber::Real(47.397742_f64 as f32)
        );
    }

    #[test]
    fn set_param_number_checks_like_the_file() {
        let mut p = PositionSection::default();
        assert!(p.set_param_number("MPC_XY_P", 1.5).unwrap());
        assert_eq!(p.MPC_XY_P, 1.5);
        assert!(!p.set_param_number("NOPE", 1.0).unwrap());
        let e = p.set_param_number("MPC_XY_P", 3.5).unwrap_err();
        assert_eq!(e.to_string(), "[position] MPC_XY_P = 3.5 is outside [0, 2]");
        assert_eq!(p.MPC_XY_P, 1.5);
        assert!(p.set_param_number("MPC_USE_HTE", 0.0).unwrap());
        assert!(!p.MPC_USE_HTE);
        let e = p.set_param_number("MPC_USE_HTE", 2.0).unwrap_err();
        assert!(
            e.reason.starts_with("must be true or false (or 0/1)"),
            "{e}"
        );
        let e = p.set_param_number("attitude_setpoint", 1.0).unwrap_err();
        assert_eq!(e.reason, "is not a number parameter");
        let mut s = ScheduleSection::default();
        let e = s.set_param_number("EKF2_PREDICT_US", 5000.5).unwrap_err();
        assert_eq!(
            e.to_string(),
            "[schedule] EKF2_PREDICT_US must be an integer, not float"
        );
        let e = s.set_param_number("EKF2_PREDICT_US", 500.0).unwrap_err();
        assert_eq!(
            e.to_string(),
            "[schedule] EKF2_PREDICT_US = 500 is outside [1000, 100000]"
        );
        assert!(s.set_param_number("EKF2_PREDICT_US", 5000.0).unwrap());
        assert_eq!(s.EKF2_PREDICT_US, 5000);
        let mut f = EstimatorSection::default();
        let e = f.set_param_number("ATT_W_ACC", f64::NAN).unwrap_err();
        assert!(e.reason.contains("must be a finite number"), "{e}");
        assert_eq!(
            PositionSection::default().param_text("MPC_XY_P").unwrap(),
            "0.95"
        );
        assert_eq!(
            PositionSection::default()
                .param_text("MPC_USE_HTE")
                .unwrap(),
            "true"
        );
        assert_eq!(
            PositionSection::default()
                .param_text("attitude_setpoint")
                .unwrap(),
            "\"geometric\""
        );
    }

    #[test]
    fn set_px4_param_validates_the_whole_config_and_changes_nothing_on_error() {
        let mut c = Config::embedded_default().unwrap();
        let before = c.clone();
        let e = c.set_px4_param("MPC_NOPE", 1.0).unwrap_err();
        assert_eq!(
            e.to_string(),
            format!("{DEFAULT_CONFIG_NAME}: unknown parameter MPC_NOPE")
        );
        let e = c.set_px4_param("home_lat", 1.0).unwrap_err();
        assert_eq!(e.reason, "unknown parameter home_lat", "only PX4 names");
        let e = c.set_px4_param("MPC_XY_P", 3.0).unwrap_err();
        assert_eq!(
            e.to_string(),
            format!("{DEFAULT_CONFIG_NAME}: [position] MPC_XY_P = 3 is outside [0, 2]")
        );
        assert_eq!(c, before);
        // In range for its section, but not below MPC_THR_MAX: the cross-field check refuses it.
        let e = c.set_px4_param("MPC_THR_MIN", 1.0).unwrap_err();
        assert!(
            e.to_string()
                .contains("[position] MPC_THR_MIN = 1 must be below MPC_THR_MAX"),
            "{e}"
        );
        assert_eq!(c, before, "nothing changed after an error");
        // EKF2_PREDICT_US must divide a second.
        assert!(c.set_px4_param("EKF2_PREDICT_US", 3000.0).is_err());
        assert_eq!(c, before);
        let e = c.set_px4_param("MC_AIRMODE", 3.0).unwrap_err();
        assert_eq!(e.location, "[mixer] MC_AIRMODE");
        assert_eq!(c, before);
        c.set_px4_param("MPC_XY_P", 1.25).unwrap();
        c.set_px4_param("EKF2_PREDICT_US", 5000.0).unwrap();
        c.set_px4_param("MC_AIRMODE", 2.0).unwrap();
        assert_eq!(c.position.MPC_XY_P, 1.25);
        assert_eq!(c.schedule().unwrap().rates().local_position_hz, 200);
        assert_eq!(
            c.mixer.airmode,
            rtflight_laws::control::allocation::Airmode::RollPitchYaw
        );
        let p = c.px4_params();
        assert_eq!(
            p.iter().find(|p| p.name == "MPC_XY_P").unwrap().value,
            ParamNumber::Real(1.25)
        );
        assert_eq!(c.param_text("position", "MPC_XY_P").unwrap(), "1.25");
        assert_eq!(c.param_text("mixer", "MC_AIRMODE").unwrap(), "2");
        assert_eq!(c.param_text("actuator.mavlink", "system_id").unwrap(), "0");
        assert_eq!(c.param_text("nope", "MPC_XY_P"), None);
    }
}

#[test]
fn every_declared_section_is_read_from_its_own_table_and_is_in_the_parameter_view() {
    let c = Config::embedded_default().unwrap();
    let viewed: Vec<&str> = c.sections().iter().map(|s| s.name()).collect();
    assert_eq!(viewed, sections::SECTION_NAMES);
    for name in sections::SECTION_NAMES {
        // Its own keys are its: an unknown one is refused under its name.
        let e = parse(&format!("[{name}]\nbogus_key = 1\n")).unwrap_err();
        assert_eq!(
            e.to_string(),
            format!("test.toml: [{name}] bogus_key is not a known key"),
            "{name}"
        );
    }
    // Every top-level table is a section, holds sections, is the mixer or the planned faults.
    assert_eq!(
        tables::top_level(),
        [
            "vehicle",
            "stack",
            "simulator",
            "sensors",
            "gcs",
            "logger",
            "schedule",
            "plant",
            "estimator",
            "commander",
            "position",
            "attitude",
            "rate",
            "actuator",
            "runtime",
            "mixer",
            "faults"
        ]
    );
    let e = parse("[simulator]\nconnect = \"tcpout:1.2.3.4:5\"\n").unwrap_err();
    assert_eq!(
        e.to_string(),
        "test.toml: [simulator] connect is not a known key (the section holds [simulator.mavlink])"
    );
}

#[test]
fn logger_intervals_are_read_per_topic_name() {
    let c = parse("[logger]\nbuffer_kib = 1024\n[logger.interval_ms]\nvehicle_attitude = 20\n")
        .unwrap();
    assert_eq!(c.logger.buffer_kib, 1024);
    assert!(c.logger.log_flights);
    assert_eq!(
        c.log_intervals_ms.iter().collect::<Vec<_>>(),
        [(&"vehicle_attitude".to_owned(), &20)],
        "every other topic is logged at its full rate"
    );
    assert!(
        Config::embedded_default()
            .unwrap()
            .log_intervals_ms
            .is_empty()
    );
}

#[test]
fn bad_logger_settings_name_the_key_and_reason() {
    let err = |text: &str| parse(text).unwrap_err().to_string();
    // The topics' names are the logger's to check (rtflight_ulog::topics::log_intervals_us).
    let e = err("[logger.interval_ms]\nvehicle_attitude = -1\n");
    assert!(e.contains("whole number of milliseconds"), "{e}");
    let e = err("[logger.interval_ms]\nvehicle_attitude = 2.5\n");
    assert!(e.contains("whole number of milliseconds"), "{e}");
    let e = err("[logger]\ninterval_ms = 3\n");
    assert!(
        e.contains("[logger.interval_ms]") && e.contains("must be a table"),
        "{e}"
    );
    let e = err("[logger]\nbuffer_kib = 1\n");
    assert!(e.contains("buffer_kib"), "{e}");
    let e = err("[logger]\nlog_flight = true\n");
    assert!(e.contains("log_flight"), "{e}");
}

#[test]
fn the_mission_trajectory_is_step_v1_6_5_or_px4() {
    use rtflight_laws::stages::position::MissionTrajectory;
    // Today's PX4 is the default, in the embedded file and without the key.
    let c = Config::embedded_default().unwrap();
    assert_eq!(c.position.trajectory, MissionTrajectory::Px4);
    assert_eq!(
        parse("[position]\n").unwrap().position.trajectory,
        MissionTrajectory::Px4
    );
    let c = parse("[position]\ntrajectory = \"step\"\n").unwrap();
    assert_eq!(c.position.trajectory, MissionTrajectory::Step);
    let c = parse("[position]\ntrajectory = \"px4\"\nMPC_ACC_HOR = 4.0\n").unwrap();
    assert_eq!(c.position.trajectory, MissionTrajectory::Px4);
    let params = c.stack_params(&crate::default_mission().unwrap()).unwrap();
    assert_eq!(params.position.mission.trajectory, MissionTrajectory::Px4);
    assert_eq!(params.position.mission.smoothing.max_acceleration.x, 4.0);
    let e = parse("[position]\ntrajectory = \"v2\"\n")
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("[position] trajectory") && e.contains("\"step\", \"v1.6.5\" or \"px4\""),
        "{e}"
    );
    let c = parse(
        "[position]\ntrajectory = \"v1.6.5\"\nMPC_DEC_HOR_MAX = 8.0\nMPC_CRUISE_90 = 2.5\n\
         [commander]\nMIS_YAW_ERR = 20.0\n",
    )
    .unwrap();
    assert_eq!(c.position.trajectory, MissionTrajectory::V165);
    let params = c.stack_params(&crate::default_mission().unwrap()).unwrap();
    assert_eq!(params.position.mission.slew.dec_hor_max, 8.0);
    assert_eq!(params.position.mission.cruise_90, 2.5);
    assert!((params.position.mission.yaw_error_max - 20f32.to_radians()).abs() < 1e-7);
    let e = parse("[position]\nMPC_CRUISE_90 = 0.5\n")
        .unwrap_err()
        .to_string();
    assert!(e.contains("MPC_CRUISE_90"), "{e}");
    let e = parse("[position]\nMPC_JERK_AUTO = 0.1\n")
        .unwrap_err()
        .to_string();
    assert!(e.contains("MPC_JERK_AUTO"), "{e}");
}
mod overrides {
    use super::*;
    use rtflight_laws::control::control_math::AttitudeSetpointConversion;
    use rtflight_laws::stages::position::MissionTrajectory;

    fn mission_with(trajectory: Option<&str>) -> MissionFile {
        let line = trajectory.map_or(String::new(), |t| format!("trajectory = \"{t}\"\n"));
        parse_mission(
            &format!("name = \"m\"\n{line}[[item]]\ntype = \"takeoff\"\naltitude = 5.0\n"),
            "m.toml",
        )
        .unwrap()
    }

    #[test]
    fn the_mission_file_overrides_the_configuration_and_the_command_line_overrides_both() {
        let config = parse("[position]\ntrajectory = \"step\"\n").unwrap();
        let none = Overrides::default();
        // The configuration's own choice when the mission names none.
        let f = Flight::new(config.clone(), mission_with(None), &none).unwrap();
        assert_eq!(f.config.position.trajectory, MissionTrajectory::Step);
        // The mission's over the configuration's.
        let f = Flight::new(config.clone(), mission_with(Some("v1.6.5")), &none).unwrap();
        assert_eq!(f.config.position.trajectory, MissionTrajectory::V165);
        assert_eq!(
            f.stack_params().unwrap().position.mission.trajectory,
            MissionTrajectory::V165
        );
        // The command line's over both, and the stage parameters are built from the result.
        let cli = Overrides {
            trajectory: Some(MissionTrajectory::Px4),
            attitude_setpoint: Some(AttitudeSetpointConversion::Linearized),
            params: vec![],
        };
        let f = Flight::new(config, mission_with(Some("v1.6.5")), &cli).unwrap();
        assert_eq!(f.config.position.trajectory, MissionTrajectory::Px4);
        let p = f.stack_params().unwrap();
        assert_eq!(p.position.mission.trajectory, MissionTrajectory::Px4);
        assert_eq!(
            p.position.control.attitude_setpoint_conversion,
            AttitudeSetpointConversion::Linearized
        );
    }

    #[test]
    fn named_parameters_apply_last_in_order_and_a_bad_one_changes_nothing() {
        let mut config = parse("").unwrap();
        let ok = Overrides {
            params: vec![("MPC_XY_P".to_owned(), 0.5), ("MPC_XY_P".to_owned(), 0.7)],
            ..Overrides::default()
        };
        config.apply(&ok).unwrap();
        assert_eq!(config.position.MPC_XY_P, 0.7);
        let before = config.clone();
        // The first is fine, the second out of range: neither stays.
        let bad = Overrides {
            attitude_setpoint: Some(AttitudeSetpointConversion::Linearized),
            params: vec![("MPC_Z_P".to_owned(), 1.5), ("MPC_XY_P".to_owned(), 3.0)],
            ..Overrides::default()
        };
        let e = config.apply(&bad).unwrap_err();
        assert_eq!(
            e.to_string(),
            "test.toml: [position] MPC_XY_P = 3 is outside [0, 2]"
        );
        assert_eq!(
            config, before,
            "a rejected override changed the configuration"
        );
        // A combination the file could not hold either: refused by the same checks.
        let crossed = Overrides {
            params: vec![
                ("MPC_THR_MIN".to_owned(), 0.95),
                ("MPC_THR_MAX".to_owned(), 0.9),
            ],
            ..Overrides::default()
        };
        let e = config.apply(&crossed).unwrap_err().to_string();
        assert!(e.contains("MPC_THR_MIN"), "{e}");
        assert_eq!(config, before);
    }
}

#[test]
fn the_sensor_source_follows_the_profile_and_a_source_it_does_not_take_is_refused() {
    use crate::SensorSource;
    let source = |text: &str| parse(text).map(|c| c.sensor_source().unwrap());
    assert_eq!(
        source("").unwrap(),
        SensorSource::Plant,
        "auto, profile sim"
    );
    assert_eq!(
        source("[stack]\nprofile = \"mavlink-sim\"\n").unwrap(),
        SensorSource::Simulator
    );
    let companion = "[stack]\nprofile = \"companion\"\n[actuator]\nbackend = \"mavlink\"\n";
    assert_eq!(source(companion).unwrap(), SensorSource::Simulator);
    let board = format!("{companion}[sensors]\nsource = \"board\"\n");
    assert_eq!(source(&board).unwrap(), SensorSource::Board);
    let c = parse(&board).unwrap();
    assert!(
        c.outputs_on_board_link(),
        "the board link carries the frames"
    );
    let link = c.board_link().unwrap();
    assert_eq!(link.endpoint.to_string(), "serial:/dev/serial0:921600");
    assert_eq!(link.outputs.endpoint, link.endpoint, "one owner per port");
    assert_eq!((link.system_id, link.component_id), (1, 1));
    for (text, why) in [
        (
            "[sensors]\nsource = \"board\"\n",
            "[sensors] source = \"board\" is not a source of profile \"sim\" (it takes \"plant\")",
        ),
        (
            "[stack]\nprofile = \"mavlink-sim\"\n[sensors]\nsource = \"plant\"\n",
            "is not a source of profile \"mavlink-sim\" (it takes \"simulator\")",
        ),
        ("[sensors]\nsource = \"iio\"\n", "[sensors] source"),
        (
            "[sensors.board]\nautopilot = \"betaflight\"\n",
            "[sensors.board] autopilot",
        ),
        (
            "[sensors]\nEKF2_REQ_NSATS = 2\n",
            "[sensors] EKF2_REQ_NSATS",
        ),
    ] {
        let e = parse(text).unwrap_err().to_string();
        assert!(e.contains(why), "{text}: {e}");
    }
}

#[test]
fn the_offboard_loss_action_takes_px4_s_names_and_says_why_the_rc_modes_are_not_offered() {
    let c = parse("[commander]\nCOM_OBL_RC_ACT = \"return\"\nCOM_OF_LOSS_T = 0.5\n").unwrap();
    assert_eq!(
        c.commander.COM_OBL_RC_ACT,
        rtflight_laws::mission::OffboardLossAction::Return
    );
    assert_eq!(c.commander.COM_OF_LOSS_T, 0.5);
    let d = Config::embedded_default().unwrap();
    assert_eq!(
        d.commander.COM_OBL_RC_ACT,
        rtflight_laws::mission::OffboardLossAction::Land
    );
    assert_eq!(d.commander.COM_FAIL_ACT_T, 5.0);
    let e = parse("[commander]\nCOM_OBL_RC_ACT = \"position\"\n")
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("COM_OBL_RC_ACT") && e.contains("no RC link"),
        "{e}"
    );
    let e = parse("[commander]\nCOM_OBL_RC_ACT = \"terminate\"\n")
        .unwrap_err()
        .to_string();
    assert!(e.contains("termination output"), "{e}");
    let e = parse("[commander]\nCOM_OF_LOSS_T = 100.0\n")
        .unwrap_err()
        .to_string();
    assert!(e.contains("COM_OF_LOSS_T"), "{e}");
    // Over the parameter protocol: PX4's numbers.
    let mut p = d.clone();
    p.set_px4_param("COM_OBL_RC_ACT", 3.0).unwrap();
    assert_eq!(
        p.commander.COM_OBL_RC_ACT,
        rtflight_laws::mission::OffboardLossAction::Return
    );
    let e = p
        .set_px4_param("COM_OBL_RC_ACT", 0.0)
        .unwrap_err()
        .to_string();
    assert!(e.contains("no RC link"), "{e}");
    assert_eq!(
        p.commander.COM_OBL_RC_ACT,
        rtflight_laws::mission::OffboardLossAction::Return,
        "unchanged"
    );
    let limits = d.offboard_limits();
    assert_eq!(limits.vel_xy_max, d.position.MPC_XY_VEL_MAX);
    assert!((limits.rate_max.x - 220f32.to_radians()).abs() < 1e-6);
}

#[test]
fn a_cruise_speed_above_the_maximum_is_flown_at_the_maximum_as_px4_flies_it() {
    let c = parse("[position]\nMPC_XY_VEL_MAX = 4.0\nMPC_XY_CRUISE = 8.0\n").unwrap();
    let m = default_mission().unwrap();
    let p = c.stack_params(&m).unwrap();
    assert_eq!(p.position.mission.cruise_speed, 4.0);
    assert_eq!(p.position.mission.smoothing.cruise_speed, 4.0);
    assert_eq!(
        c.position.MPC_XY_CRUISE, 8.0,
        "the parameter keeps its value"
    );
}

#[test]
fn every_px4_parameter_name_is_in_one_section_only() {
    // A ground station's list and `params export` name each parameter once; two sections
    // with one name would make an export that its own import refuses.
    let c = parse("").unwrap();
    let names: Vec<&str> = c.px4_params().iter().map(|p| p.name).collect();
    let mut unique = names.clone();
    unique.dedup();
    assert_eq!(names, unique, "a PX4 name is given twice");
}

#[test]
fn the_magnetometer_fusion_takes_px4_s_names_and_numbers_and_says_why_none_is_not_offered() {
    use rtflight_laws::estimation::ekf::MagFusion;
    let d = Config::embedded_default().unwrap();
    assert_eq!(d.estimator.EKF2_MAG_TYPE, MagFusion::Automatic);
    assert_eq!(d.estimator.EKF2_HDG_GATE, 2.6);
    let c = parse("[estimator]\nEKF2_MAG_TYPE = \"heading\"\nEKF2_HDG_GATE = 3.5\n").unwrap();
    assert_eq!(c.estimator.EKF2_MAG_TYPE, MagFusion::Heading);
    let ekf = c
        .stack_params(&default_mission().unwrap())
        .unwrap()
        .estimator
        .estimator
        .ekf;
    assert_eq!(ekf.mag_fusion, MagFusion::Heading);
    assert_eq!(ekf.heading_gate, 3.5);
    let e = parse("[estimator]\nEKF2_MAG_TYPE = \"none\"\n")
        .unwrap_err()
        .to_string();
    assert!(e.contains("EKF2_MAG_TYPE") && e.contains("GPS yaw"), "{e}");
    let e = parse("[estimator]\nEKF2_HDG_GATE = 0.5\n")
        .unwrap_err()
        .to_string();
    assert!(e.contains("EKF2_HDG_GATE"), "{e}");
    // A ground station sets PX4's numbers.
    let mut p = d.clone();
    p.set_px4_param("EKF2_MAG_TYPE", 2.0).unwrap();
    assert_eq!(p.estimator.EKF2_MAG_TYPE, MagFusion::ThreeAxis);
    let e = p
        .set_px4_param("EKF2_MAG_TYPE", 5.0)
        .unwrap_err()
        .to_string();
    assert!(e.contains("GPS yaw"), "{e}");
    assert_eq!(p.estimator.EKF2_MAG_TYPE, MagFusion::ThreeAxis, "unchanged");
}

#[test]
fn the_ekf_is_the_default_and_check_config_warns_when_it_expects_a_lag_the_plant_lacks() {
    let c = Config::embedded_default().unwrap();
    assert_eq!(
        c.estimator.filter,
        rtflight_laws::estimation::EstimatorFilter::Ekf
    );
    assert_eq!(parse("").unwrap().estimator.filter, c.estimator.filter);
    assert!(c.advisories().is_empty(), "{:?}", c.advisories());
    // An ideal plant: no lag, no wander; the EKF still expects both.
    let ideal = parse("[plant]\nnoise = false\n").unwrap();
    let advice = ideal.advisories();
    assert_eq!(advice.len(), 2, "{advice:?}");
    assert!(
        advice[0].contains("EKF2_GPS_DELAY = 110 ms")
            && advice[0].contains("set EKF2_GPS_DELAY = 0")
    );
    assert!(advice[1].contains("gps_correlated_error_horizontal"));
    // Told so, nothing to say; nor for the complementary pair, which assumes no lag.
    let told = "[plant]\nnoise = false\n[estimator]\nEKF2_GPS_DELAY = 0\n\
                gps_correlated_error_horizontal = 0\ngps_correlated_error_vertical = 0\n";
    assert!(parse(told).unwrap().advisories().is_empty());
    let comp = parse("[plant]\nnoise = false\n[estimator]\nfilter = \"complementary\"\n").unwrap();
    assert!(comp.advisories().is_empty());
    // A plant lag the EKF does not know of.
    let lagging = parse("[plant]\nSIM_GPS1_LAG_MS = 300\n").unwrap();
    assert!(lagging.advisories()[0].contains("(SIM_GPS1_LAG_MS)"));
}

#[test]
fn every_error_of_a_file_is_listed_not_only_the_first() {
    let text = "[positon]\nMPC_XY_P = 1.0\n\
                [position]\nMPC_XY_P = 3.5\nMPC_Z_P = 1.0\n\
                [attitude]\nMC_ROLL_PP = 6.5\n\
                [runtime.mixer]\npriority = 120\n\
                [logger]\nbuffer_kib = 1\n\
                [[faults.sensor]]\nsensor = \"gyro\"\nat_s = \"soon\"\n";
    let errors = Config::errors_in(text, "f.toml");
    let shown: Vec<String> = errors.iter().map(ToString::to_string).collect();
    for expected in [
        "f.toml: [positon] is not a known section",
        "f.toml: [position] MPC_XY_P = 3.5 is outside [0, 2]",
        "f.toml: [attitude] MC_ROLL_PP is not a known key",
        "f.toml: [runtime.mixer] priority",
        "f.toml: [logger] buffer_kib",
        "f.toml: [[faults.sensor]] 1",
    ] {
        assert!(
            shown.iter().any(|e| e.starts_with(expected)),
            "{expected:?} not in {shown:#?}"
        );
    }
    assert_eq!(shown.len(), 6, "{shown:#?}");
    // The first one listed is the one a process stops at.
    assert_eq!(Config::parse(text, "f.toml").unwrap_err(), errors[0]);
    // A valid file has none; a syntax error is the one error there is.
    assert!(Config::errors_in("[position]\nMPC_XY_P = 1.0\n", "f.toml").is_empty());
    assert!(Config::errors_in(DEFAULT_CONFIG, "d.toml").is_empty());
    let syntax = Config::errors_in("[position\nMPC_XY_P = 1", "f.toml");
    assert_eq!(syntax.len(), 1);
    assert!(syntax[0].reason.contains("is not valid TOML"), "{syntax:?}");
}

#[test]
fn a_location_is_taken_out_of_the_file_as_it_names_it() {
    let mut root: toml::Table = "[position]\nMPC_XY_P = 1.0\nMPC_Z_P = 1.0\n\
                                 [runtime.mixer]\ncore = 7\n\
                                 [[faults.sensor]]\nsensor = \"gyro\"\n"
        .parse()
        .unwrap();
    assert!(tables::remove_location(&mut root, "[position] MPC_XY_P"));
    assert!(!tables::remove_location(&mut root, "[position] MPC_XY_P"));
    assert!(root["position"].as_table().unwrap().contains_key("MPC_Z_P"));
    assert!(tables::remove_location(
        &mut root,
        "[runtime.mixer] core = 7"
    ));
    assert!(tables::remove_location(
        &mut root,
        "[[faults.sensor]] 1 sensor"
    ));
    assert!(!root["faults"].as_table().unwrap().contains_key("sensor"));
    assert!(tables::remove_location(&mut root, "[position]"));
    assert!(!root.contains_key("position"));
    for nothing in [
        "",
        "item 3 field `lat`",
        "[nosuch] key",
        "[runtime.plant] core",
    ] {
        assert!(!tables::remove_location(&mut root, nothing), "{nothing}");
    }
}
