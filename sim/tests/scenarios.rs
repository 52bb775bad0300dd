//! Scenario files: every shipped one loads; unknown keys, missing keys and
//! impossible values are errors that name the key.

use pipetrack_sim::{Scenario, ScenarioError, DEFAULT_SCENARIO_TOML};

fn err(text: &str) -> ScenarioError {
    Scenario::from_toml_str(text, "test.toml").expect_err("should be refused")
}

/// The default scenario with `old` replaced by `new` (which must occur).
fn edited(old: &str, new: &str) -> String {
    assert!(DEFAULT_SCENARIO_TOML.contains(old), "{old}");
    DEFAULT_SCENARIO_TOML.replacen(old, new, 1)
}

#[test]
fn every_shipped_scenario_loads() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios");
    let mut names = Vec::new();
    for e in std::fs::read_dir(&dir).unwrap() {
        let p = e.unwrap().path();
        if p.extension().is_some_and(|x| x == "toml") {
            let sc = Scenario::load(&p).unwrap_or_else(|e| panic!("{e}"));
            assert_eq!(format!("{}.toml", sc.name), p.file_name().unwrap().to_string_lossy());
            names.push(sc.name);
        }
    }
    names.sort();
    assert_eq!(
        names,
        [
            "pool-corner",
            "pool-current",
            "pool-s-bend",
            "pool-search",
            "pool-straight",
            "seabed-long"
        ]
    );
    // The built-in default is the shipped default file.
    let file = Scenario::load(&dir.join("pool-straight.toml")).unwrap();
    assert_eq!(file, Scenario::builtin_default());
}

#[test]
fn unknown_keys_are_named_with_their_section() {
    let e = err(&edited("turbidity = 0.1", "turbidity = 0.1\nclarity = 3"));
    assert_eq!(e.key(), Some("water.clarity"), "{e}");
    assert!(e.to_string().contains("clarity"), "{e}");
    let e = err(&edited("speed_m_s = 0.08", "speed = 0.08"));
    assert_eq!(e.key(), Some("robot.speed"), "{e}");
    let e = err(&edited("seed = 1", "seed = 1\nrandom = true"));
    assert_eq!(e.key(), Some("random"), "{e}");
    let e = err(&format!("{DEFAULT_SCENARIO_TOML}\n[physics]\nmass = 3.0\n"));
    assert_eq!(e.key(), Some("physics.mass"), "{e}");
}

#[test]
fn missing_and_mistyped_keys_are_named() {
    let e = err(&edited("start = [0.3, 0.95, 5.0]\n", ""));
    assert!(e.to_string().contains("start"), "{e}");
    assert_eq!(e.key(), Some("robot.start"), "{e}");
    let e = err(&edited("colour = \"white\"", "colour = \"purple\""));
    assert!(e.to_string().contains("purple"), "{e}");
    assert_eq!(e.key(), Some("pipe.colour"), "{e}");
    let e = err(&edited("kind = \"pool\"", "kind = \"lake\""));
    assert_eq!(e.key(), Some("world.kind"), "{e}");
    let e = err(&edited("duration_s = 60.0", "duration_s = \"long\""));
    assert_eq!(e.key(), Some("duration_s"), "{e}");
}

#[test]
fn impossible_values_are_named() {
    let cases: &[(&str, &str, &str)] = &[
        ("turbidity = 0.1", "turbidity = 1.5", "water.turbidity"),
        (
            "current_m_s = [0.0, 0.0]",
            "current_m_s = [2.0, 0.0]",
            "water.current_m_s",
        ),
        ("diameter_m = 0.05", "diameter_m = -0.05", "pipe.diameter_m"),
        ("diameter_m = 0.05", "diameter_m = 0.46", "pipe.diameter_m"),
        ("buried_m = []", "buried_m = [[1.0, 9.0]]", "pipe.buried_m[0]"),
        (
            "buried_m = []",
            "buried_m = [[0.5, 0.6], [0.9, 0.8]]",
            "pipe.buried_m[1]",
        ),
        (
            "[[0.3, 1.0], [2.6, 1.0]]",
            "[[0.3, 1.0], [3.6, 1.0]]",
            "pipe.points_m[1]",
        ),
        ("[[0.3, 1.0], [2.6, 1.0]]", "[[0.3, 1.0]]", "pipe.points_m"),
        (
            "[[0.3, 1.0], [2.6, 1.0]]",
            "[[0.3, 1.0], [0.3, 1.0]]",
            "pipe.points_m[1]",
        ),
        (
            "size_m = [2.87, 2.01, 1.00]",
            "size_m = [2.87, 0.0, 1.00]",
            "world.size_m[1]",
        ),
        ("start = [0.3, 0.95, 5.0]", "start = [0.1, 0.95, 5.0]", "robot.start"),
        ("altitude_m = 0.45", "altitude_m = 1.2", "robot.altitude_m"),
        ("speed_m_s = 0.08", "speed_m_s = 0.0", "robot.speed_m_s"),
        ("duration_s = 60.0", "duration_s = -1.0", "duration_s"),
        ("name = \"pool-straight\"", "name = \" \"", "name"),
    ];
    for &(old, new, key) in cases {
        let e = err(&edited(old, new));
        assert!(matches!(e, ScenarioError::Invalid { .. }), "{new}: {e}");
        assert_eq!(e.key(), Some(key), "{new}: {e}");
        assert!(e.to_string().contains(key), "{e}");
    }
    // Sections the default leaves out.
    let extra: &[(&str, &str)] = &[
        ("[camera]\npitch_deg = 20.0\n", "camera.pitch_deg"),
        ("[camera]\nhfov_deg = 190.0\n", "camera.hfov_deg"),
        ("[physics]\nmass_kg = 0.0\n", "physics.mass_kg"),
        ("[physics]\nactuator_delay_s = -0.1\n", "physics.actuator_delay_s"),
        ("[physics.legs]\nleg_radius_m = 0.0\n", "physics.legs.leg_radius_m"),
    ];
    for &(add, key) in extra {
        let e = err(&format!("{DEFAULT_SCENARIO_TOML}\n{add}"));
        assert_eq!(e.key(), Some(key), "{add}: {e}");
    }
}
