use super::*;

#[test]
fn embedded_default_yaml_is_exactly_the_documented_defaults() {
    assert_eq!(Config::from_yaml(DEFAULT_YAML).unwrap(), Config::default());
}

#[test]
fn seed_yaml_is_the_seed() {
    // The core reads no files: the repository's config/seed.yaml, embedded at build time.
    let c = Config::from_yaml(include_str!("../../../../config/seed.yaml")).unwrap();
    assert_eq!(c.integrator, Integrator::Euler);
    assert_eq!(c.period_ns(), 1_000_000);
    assert!(!c.ground.enabled && !c.motors.saturation);
    assert_eq!(c.motors.time_constant, 0.0);
    assert_eq!(c.airframe.linear_drag, [0.0; 3]);
    assert_eq!(c.imu, ImuParams::IDEAL);
    assert_eq!(
        (
            c.airframe.mass,
            c.airframe.arm_length,
            c.airframe.drag_ratio
        ),
        (0.8, 0.5, 100.0)
    );
}

#[test]
fn to_yaml_round_trips() {
    let mut c = Config::default();
    c.airframe.mass = 1.25;
    c.integrator = Integrator::Euler;
    c.seed = 99;
    assert_eq!(Config::from_yaml(&c.to_yaml()).unwrap(), c);
}

#[test]
fn omitted_keys_take_defaults() {
    let c = Config::from_yaml("quadsim:\n  ros__parameters:\n    airframe: {mass: 2.0}\n").unwrap();
    assert_eq!(c.airframe.mass, 2.0);
    assert_eq!(c.airframe.inertia, Airframe::default().inertia);
    assert_eq!(c.rate_hz, 1000.0);
}

#[test]
fn wildcard_and_namespaced_sections_are_accepted() {
    for top in ["/**", "/quad/quadsim", "quadsim"] {
        let c = Config::from_yaml(&format!("{top}:\n  ros__parameters:\n    seed: 3\n")).unwrap();
        assert_eq!(c.seed, 3);
    }
    let e = Config::from_yaml("other_node:\n  ros__parameters: {}\n").unwrap_err();
    assert!(e.to_string().contains("other_node"), "{e}");
}
