//! `rtflight params export|import` as a user runs them: export, edit a value as one would in
//! QGroundControl, import onto the default configuration, fly-ready TOML out.
#![allow(
    clippy::float_cmp,
    reason = "the values compared are exact by construction (a zero, a copy, a parsed or decoded literal); a tolerance would hide a changed result"
)]

mod common;

use std::process::Command;

fn rtflight() -> Command {
    Command::new(env!("CARGO_BIN_EXE_rtflight"))
}

fn stderr(out: &std::process::Output) -> String {
    String::from_utf8_lossy(&out.stderr).into_owned()
}

#[test]
fn export_edit_import_gives_a_config_that_check_config_accepts() {
    let dir = common::temp_dir("params-cli");
    let params = dir.join("x500.params");
    let out = rtflight()
        .args(["params", "export", "-o"])
        .arg(&params)
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", stderr(&out));
    let text = std::fs::read_to_string(&params).unwrap();
    assert!(
        text.starts_with("# Onboard parameters for Vehicle 1\n"),
        "{text}"
    );
    assert!(text.contains("\n# Vehicle-Id Component-Id Name Value Type\n"));
    assert!(text.contains("\n1\t1\tMPC_XY_CRUISE\t5\t9\n"), "{text}");
    assert!(text.contains("\n1\t1\tMPC_THR_HOVER\t0.6\t9\n"));

    // The same on standard output.
    let stdout = rtflight().args(["params", "export"]).output().unwrap();
    assert!(stdout.status.success());
    assert_eq!(String::from_utf8(stdout.stdout).unwrap(), text);

    let edited = text.replace("\tMPC_XY_CRUISE\t5\t9\n", "\tMPC_XY_CRUISE\t7.5\t9\n");
    assert_ne!(edited, text);
    std::fs::write(&params, edited).unwrap();
    let toml = dir.join("tuned.toml");
    let out = rtflight()
        .args(["params", "import"])
        .arg(&params)
        .arg("-o")
        .arg(&toml)
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", stderr(&out));
    assert!(
        stderr(&out).contains("1 parameter changed")
            && stderr(&out).contains("MPC_XY_CRUISE = 7.5 (was 5)"),
        "{}",
        stderr(&out)
    );
    let written = std::fs::read_to_string(&toml).unwrap();
    let position = written.find("\n[position]").unwrap();
    let next = written[position + 1..].find("\n[").unwrap() + position + 1;
    assert!(
        written[position..next].contains("\nMPC_XY_CRUISE = 7.5"),
        "{written}"
    );
    // The only difference to the base, header comments aside, is the imported value.
    let body: Vec<&str> = written
        .lines()
        .filter(|l| !l.starts_with("# rtflight params import") && !l.starts_with("#   "))
        .collect();
    let base: Vec<&str> = rtflight_config::DEFAULT_CONFIG.lines().collect();
    assert_eq!(body.len(), base.len());
    let differing: Vec<(&&str, &&str)> = body.iter().zip(&base).filter(|(a, b)| a != b).collect();
    assert_eq!(differing.len(), 1, "{differing:?}");
    assert!(
        differing[0].0.starts_with("MPC_XY_CRUISE = 7.5"),
        "{differing:?}"
    );

    let config = rtflight_config::Config::load(&toml).unwrap();
    assert_eq!(config.position.MPC_XY_CRUISE, 7.5);
    let mut expected = common::default_config();
    expected.position.MPC_XY_CRUISE = 7.5;
    expected.file.clone_from(&config.file);
    assert_eq!(config, expected, "everything else is the base's");
    let check = rtflight().arg("check-config").arg(&toml).output().unwrap();
    assert!(check.status.success(), "{}", stderr(&check));

    // Importing onto a base file: the edit goes into that file's text.
    let base = dir.join("base.toml");
    std::fs::write(&base, "[position]\nMPC_XY_P = 1.0   # tuned\n").unwrap();
    std::fs::write(&params, "1\t1\tMPC_XY_P\t1.5\t9\n").unwrap();
    let out = rtflight()
        .args(["params", "import"])
        .arg(&params)
        .arg("--config")
        .arg(&base)
        .arg("-o")
        .arg(&toml)
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", stderr(&out));
    let written = std::fs::read_to_string(&toml).unwrap();
    assert!(
        written.ends_with("[position]\nMPC_XY_P = 1.5   # tuned\n"),
        "{written}"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_bad_params_file_names_the_line_and_writes_nothing() {
    let dir = common::temp_dir("params-cli-bad");
    let params = dir.join("bad.params");
    let toml = dir.join("out.toml");
    let cases = [
        (
            "# Onboard parameters for Vehicle 1\n#\n1\t1\tMPC_XY_P\t1.0\t9\n1\t1\tMPC_Z_P\t1.0\n",
            "line 4 has 4 columns",
        ),
        (
            "1\t1\tMPC_XY_P\t1.0\t9\n1\t1\tMPC_Z_P\t7\t9\n",
            "line 2 MPC_Z_P: [position] MPC_Z_P = 7 is outside [0, 2]",
        ),
        (
            "1\t1\tMPC_XY_P\t1.0\t9\n\n1\t1\tSYS_AUTOSTART\t4001\t6\n",
            "line 3 SYS_AUTOSTART: unknown parameter SYS_AUTOSTART",
        ),
        (
            "1\t1\tMPC_XY_P\tfast\t9\n",
            "line 1 MPC_XY_P: value \"fast\" is not a number",
        ),
    ];
    for (text, expected) in cases {
        std::fs::write(&params, text).unwrap();
        let out = rtflight()
            .args(["params", "import"])
            .arg(&params)
            .arg("-o")
            .arg(&toml)
            .output()
            .unwrap();
        assert!(!out.status.success());
        let message = stderr(&out);
        assert!(
            message.contains(&format!("{}: {expected}", params.display())),
            "{message}"
        );
        assert!(message.contains("nothing written"), "{message}");
        assert!(!toml.exists(), "no output after an error");
    }
    std::fs::remove_dir_all(&dir).unwrap();
}
