//! The engine alone: no DDS, no files, no clock.

use super::*;
use crate::command::Mode;
use crate::msg::{Header, Time};

fn wire(mode: Mode, u: [f64; 4]) -> msg::Command {
    msg::Command {
        header: Header::default(),
        mode: mode.wire(),
        u,
    }
}

fn to(vehicle: usize, c: msg::Command) -> VehicleCommand {
    VehicleCommand { vehicle, msg: c }
}

fn airborne() -> Config {
    let mut c = Config::default();
    c.initial_state.position = [0.0, 0.0, 5.0];
    c
}

fn node(config: &Config) -> Engine {
    Engine::new(
        EngineSpec::node(config, 0, "/quadsim"),
        &[VehicleSpec::single(config)],
        &Inputs::default(),
    )
}

fn run(e: &mut Engine, inputs: &Inputs) -> u64 {
    match e.tick(inputs) {
        Tick::Stepped(o) => o.tick,
        Tick::Halted { at, .. } => panic!("halted at {at}"),
    }
}

fn z(e: &Engine) -> f64 {
    e.output().states[0].pose.pose.position.z
}

#[test]
fn a_command_received_before_tick_k_drives_the_state_of_tick_k_plus_1() {
    let config = airborne();
    let (mut a, mut b) = (node(&config), node(&config));
    let none = Inputs::default();
    for _ in 0..5 {
        run(&mut a, &none);
        run(&mut b, &none);
    }
    assert_eq!(a.tick_index(), 5);
    let climb = Inputs::commands(vec![to(0, wire(Mode::Rates, [30.0, 0.0, 0.0, 0.0]))]);
    // The state at tick 5 is out before the command: same in both.
    assert_eq!(a.output().states, b.output().states);
    assert_eq!(run(&mut a, &climb), 6);
    run(&mut b, &none);
    // Tick 6 is the first state the command drives: higher acceleration, so higher z.
    assert!(z(&a) > z(&b), "{} vs {}", z(&a), z(&b));
    assert_eq!(a.counters().accepted, 1);
}

#[test]
fn the_watchdog_engages_at_the_timeout_and_clears_on_the_next_command() {
    let mut config = airborne();
    config.command.timeout = 0.5;
    let mut e = node(&config);
    let hover = Inputs::commands(vec![to(0, wire(Mode::Rates, [9.81, 0.0, 0.0, 0.0]))]);
    run(&mut e, &hover); // received at tick 0 (t = 0)
    let none = Inputs::default();
    for k in 1..500 {
        run(&mut e, &none);
        assert!(!e.failsafe_engaged(), "engaged at tick {k}");
    }
    // Tick 500 runs at t = 0.5 s: 0.5 s without a command.
    assert!(matches!(
        e.tick(&none),
        Tick::Stepped(TickOutput {
            events: [Event::Failsafe {
                vehicle: 0,
                event: FailsafeEvent::Engaged
            }],
            ..
        })
    ));
    assert!(e.failsafe_engaged());
    let Tick::Stepped(o) = e.tick(&hover) else {
        panic!("halted")
    };
    assert_eq!(
        o.events,
        [Event::Failsafe {
            vehicle: 0,
            event: FailsafeEvent::Cleared
        }]
    );
    assert!(!e.failsafe_engaged());
    assert_eq!(e.counters().failsafe_engaged, 1);
}

#[test]
fn tf_clock_and_diagnostics_come_at_their_rates() {
    let mut config = airborne();
    config.publish.tf_rate_hz = 100.0;
    config.publish.diagnostics_rate_hz = 2.0;
    config.publish.clock_rate_hz = 250.0;
    config.clock = ClockMode::Lockstep;
    let mut e = node(&config);
    let o = e.output();
    assert!(o.tf.is_some() && o.clock.is_some() && !o.diagnostics_due);
    let (mut tf, mut clock, mut diag) = (vec![], vec![], vec![]);
    for _ in 0..1000 {
        let Tick::Stepped(o) = e.tick(&Inputs::default()) else {
            panic!("halted")
        };
        let k = o.tick;
        if let Some(t) = o.tf {
            assert_eq!(t.transforms[0].header.stamp, Time::from(o.stamp));
            assert_eq!(
                t.transforms[0].transform.translation,
                o.states[0].pose.pose.position
            );
            tf.push(k);
        }
        if let Some(c) = o.clock {
            assert_eq!(c.clock, Time::from(Stamp::from_nanos(k * 1_000_000)));
            clock.push(k);
        }
        if o.diagnostics_due {
            diag.push(k);
        }
    }
    assert_eq!(tf, (1..=100).map(|i| i * 10).collect::<Vec<_>>());
    assert_eq!(clock, (1..=250).map(|i| i * 4).collect::<Vec<_>>());
    assert_eq!(diag, [500, 1000]);
    let d = e.report(&Health::default()).clone();
    assert_eq!(e.output().diagnostics, Some(&d));
    let values: Vec<_> = d.status[0]
        .values
        .iter()
        .map(|kv| (kv.key.as_str(), kv.value.as_str()))
        .collect();
    assert_eq!(values[0], ("clock", "lockstep"));
    assert_eq!(values[1], ("ticks", "1000"));
    assert_eq!(d.header.stamp, Time { sec: 1, nanosec: 0 });
    // Realtime has no /clock.
    config.clock = ClockMode::Realtime;
    let mut e = node(&config);
    assert!(e.output().clock.is_none());
    assert!(matches!(
        e.tick(&Inputs::default()),
        Tick::Stepped(TickOutput { clock: None, .. })
    ));
}

#[test]
fn a_reset_puts_the_vehicle_back_where_it_started() {
    let config = airborne();
    let fly = Inputs::commands(vec![to(0, wire(Mode::Rates, [12.0, 0.5, -0.2, 1.0]))]);
    let mut fresh = node(&config);
    run(&mut fresh, &fly);
    let mut e = node(&config);
    run(&mut e, &fly);
    for _ in 0..300 {
        run(&mut e, &Inputs::default());
    }
    assert!((z(&e) - 5.0).abs() > 0.05, "it flew: z = {}", z(&e));
    let mut reset_and_fly = Inputs::default();
    reset_and_fly.push(Input::Reset(Some(0)));
    reset_and_fly.events.extend(fly.events.iter().cloned());
    assert_eq!(run(&mut e, &reset_and_fly), 302);
    // The same first step from the initial state as a fresh engine's (RNG reseeded too).
    assert_eq!(
        e.outputs(0).map(|o| o.body),
        fresh.outputs(0).map(|o| o.body)
    );
    assert_eq!(
        e.output().states[0].pose.pose,
        fresh.output().states[0].pose.pose
    );
    assert_eq!(e.counters().resets, 1);
    assert!(e
        .output()
        .events
        .contains(&Event::Reset { vehicle: Some(0) }));
}

#[test]
fn bad_commands_are_rejected_counted_and_never_applied() {
    let config = airborne();
    let mut e = node(&config);
    let mut reference = node(&config);
    let mut bad = Inputs::default();
    bad.push(Input::Undecodable(3));
    bad.events.extend(
        [
            to(0, wire(Mode::Rates, [f64::NAN, 0.0, 0.0, 0.0])),
            to(
                0,
                msg::Command {
                    mode: 9,
                    ..wire(Mode::Rates, [9.81, 0.0, 0.0, 0.0])
                },
            ),
        ]
        .map(Input::Command),
    );
    let Tick::Stepped(o) = e.tick(&bad) else {
        panic!("halted")
    };
    assert_eq!(o.events.len(), 3, "{:?}", o.events);
    run(&mut reference, &Inputs::default());
    assert_eq!(e.output().states, reference.output().states);
    assert_eq!((e.counters().accepted, e.counters().rejected), (0, 5));
}

#[test]
fn three_vehicles_with_different_commands_fly_as_three_engines_would() {
    let config = airborne();
    let specs: Vec<VehicleSpec> = (0..3)
        .map(|i| VehicleSpec {
            seed: 100 + i,
            body_frame: format!("quad{i}/base_link"),
            ..VehicleSpec::single(&config)
        })
        .collect();
    let commands = [
        wire(Mode::Rates, [11.0, 0.2, 0.0, 0.0]),
        wire(Mode::Rates, [9.0, 0.0, -0.3, 0.5]),
        wire(Mode::Mixer, [9.81, 0.0, 0.0, 0.0]),
    ];
    let spec = EngineSpec::node(&config, 0, "/quadsim");
    let mut fleet = Engine::new(spec.clone(), &specs, &Inputs::default());
    let mut alone: Vec<Engine> = specs
        .iter()
        .map(|s| Engine::new(spec.clone(), std::slice::from_ref(s), &Inputs::default()))
        .collect();
    for k in 0..400u64 {
        // Vehicle i gets its command on ticks that are multiples of i + 1 only.
        let mut all = Inputs::default();
        for (i, e) in alone.iter_mut().enumerate() {
            let mut own = Inputs::default();
            if k % (i as u64 + 1) == 0 {
                own.push(Input::Command(to(0, commands[i].clone())));
                all.push(Input::Command(to(i, commands[i].clone())));
            }
            run(e, &own);
        }
        run(&mut fleet, &all);
    }
    let out = fleet.output();
    for (i, e) in alone.iter().enumerate() {
        assert_eq!(out.states[i], e.output().states[0], "vehicle {i}");
        assert_eq!(
            out.tf.map(|t| &t.transforms[i]),
            e.output().tf.map(|t| &t.transforms[0]),
            "vehicle {i} /tf"
        );
    }
    assert_eq!(out.states[1].imu.header.frame_id, "quad1/base_link");
    // They did fly apart.
    let zs: Vec<f64> = out.states.iter().map(|s| s.pose.pose.position.z).collect();
    assert!(zs[0] > zs[2] && zs[2] > zs[1], "{zs:?}");
}

#[test]
fn a_non_finite_state_under_stop_halts_at_the_last_finite_tick() {
    let mut config = airborne();
    config.on_non_finite = NonFinitePolicy::Stop;
    // Drag on a 1e-300 kg vehicle moving at 1 m/s: the first step overflows.
    config.airframe.mass = 1e-300;
    config.initial_state.velocity = [1.0, 0.0, 0.0];
    let mut e = node(&config);
    let before = e.output().states[0].clone();
    assert!(matches!(
        e.tick(&Inputs::default()),
        Tick::Halted {
            at: 1,
            events: [Event::NonFinite {
                vehicle: 0,
                reset: false
            }]
        }
    ));
    assert_eq!((e.halted_at(), e.tick_index()), (Some(1), 0));
    assert_eq!(e.output().states[0], before, "the last finite state stays");
    assert!(matches!(
        e.tick(&Inputs::default()),
        Tick::Halted { at: 1, .. }
    ));
    // Under `reset` the run goes on from the initial state.
    config.on_non_finite = NonFinitePolicy::Reset;
    let mut e = node(&config);
    assert!(matches!(
        e.tick(&Inputs::default()),
        Tick::Stepped(TickOutput { tick: 1, .. })
    ));
    assert_eq!((e.counters().non_finite, e.counters().resets), (1, 0));
    assert_eq!(
        e.output().events,
        [Event::NonFinite {
            vehicle: 0,
            reset: true
        }]
    );
}

fn set(key: &str, v: ParamValue) -> Inputs {
    Inputs {
        events: vec![Input::Parameters(vec![(key.to_string(), v)])],
    }
}

#[test]
fn a_shorter_command_timeout_set_at_a_tick_makes_the_failsafe_fire_sooner() {
    let config = airborne(); // timeout 0.5 s
    let mut e = node(&config);
    let hover = Inputs::commands(vec![to(0, wire(Mode::Rates, [9.81, 0.0, 0.0, 0.0]))]);
    run(&mut e, &hover); // received at tick 0
    let none = Inputs::default();
    for _ in 1..200 {
        run(&mut e, &none);
    }
    // At tick 200 (0.2 s) the timeout becomes 0.15 s: the command of tick 0 is then stale
    // (with the 0.5 s it had, it would engage only at tick 500).
    let Tick::Stepped(out) = e.tick(&set("command.timeout", ParamValue::Double(0.15))) else {
        panic!("halted")
    };
    assert!(
        out.events.contains(&Event::Parameters { n: 1 }),
        "{:?}",
        out.events
    );
    // Engaged at once (tick 200), with the change.
    assert!(out.events.contains(&Event::Failsafe {
        vehicle: 0,
        event: FailsafeEvent::Engaged
    }));
    let ev = out
        .parameter_event
        .expect("the change is in the output")
        .clone();
    assert_eq!(ev.stamp, Time::from(e.stamp(200)));
    assert_eq!(ev.node, "/quadsim");
    assert_eq!(
        ev.changes(),
        [("command.timeout".to_string(), ParamValue::Double(0.15))]
    );
    assert!(e.failsafe_engaged(), "not engaged right after the change");
    assert_eq!(e.spec().config.command.timeout, 0.15);
    // The event is only on that tick's output.
    run(&mut e, &none);
    assert!(e.output().parameter_event.is_none());
}

#[test]
fn runtime_parameters_retune_the_imu_the_limits_and_the_cadence() {
    let mut config = airborne();
    config.imu = crate::sensors::ImuParams::IDEAL;
    let mut e = node(&config);
    let none = Inputs::default();
    run(&mut e, &none);
    assert_eq!(e.output().states[0].imu.angular_velocity_covariance[0], 0.0);
    let noisy = Inputs {
        events: vec![Input::Parameters(vec![
            ("imu.gyro_noise_density".into(), ParamValue::Double(0.01)),
            ("command.limits.collective".into(), ParamValue::Double(5.0)),
            ("publish.tf_rate_hz".into(), ParamValue::Double(10.0)),
        ])],
    };
    run(&mut e, &noisy);
    let s = &e.output().states[0];
    let var = 0.01f64.powi(2) / config.dt();
    assert!((s.imu.angular_velocity_covariance[0] - var).abs() < 1e-12 * var);
    // A gyro that was ideal now reads noise (the vehicle is not rotating).
    let g = e.outputs(0).unwrap().imu.gyro;
    assert!(g.norm() > 0.0, "{g:?}");
    // The new collective limit rejects a command the old one allowed.
    run(
        &mut e,
        &Inputs::commands(vec![to(0, wire(Mode::Rates, [9.81, 0.0, 0.0, 0.0]))]),
    );
    assert_eq!(e.counters().rejected, 1);
    // /tf every 100 ticks now.
    let tf_ticks: Vec<u64> = (0..300)
        .filter_map(|_| match e.tick(&none) {
            Tick::Stepped(o) => o.tf.map(|_| o.tick),
            Tick::Halted { .. } => None,
        })
        .collect();
    assert_eq!(tf_ticks, [100, 200, 300]);
}

#[test]
fn refused_parameter_changes_change_nothing() {
    let config = airborne();
    let (mut a, mut b) = (node(&config), node(&config));
    let none = Inputs::default();
    let bad = Inputs {
        events: vec![Input::Parameters(vec![
            ("command.timeout".into(), ParamValue::Double(0.1)),
            ("airframe.mass".into(), ParamValue::Double(9.0)),
        ])],
    };
    let Tick::Stepped(out) = a.tick(&bad) else {
        panic!("halted")
    };
    assert_eq!(out.events, [Event::ParametersRefused]);
    assert!(out.parameter_event.is_none());
    run(&mut b, &none);
    assert_eq!(a.spec().config, b.spec().config);
    assert_eq!(a.output().states, b.output().states);
}

fn drag_free() -> Config {
    let mut c = Config::default();
    c.airframe.linear_drag = [0.0; 3];
    c
}

fn teleport(vehicle: usize, patch: EntityPatch) -> Input {
    Input::SetEntity {
        vehicle,
        patch: patch.checked(true).unwrap(),
    }
}

fn one(input: Input) -> Inputs {
    Inputs {
        events: vec![input],
    }
}

#[test]
fn a_teleported_vehicle_flies_ballistically_from_its_new_state() {
    // Motors off (`command.initial: idle`), no drag: after the teleport only gravity acts, so
    // p(t) = p0 + v0 t − g t²/2 exactly (RK4 integrates a quadratic without error).
    let config = drag_free();
    let mut e = node(&config);
    run(&mut e, &Inputs::default());
    let (p0, v0) = (
        nalgebra::Vector3::new(3.0, -2.0, 50.0),
        nalgebra::Vector3::new(1.5, 0.5, 4.0),
    );
    let set = one(teleport(
        0,
        EntityPatch {
            position: Some(p0),
            velocity: Some(v0),
            ..EntityPatch::default()
        },
    ));
    // Read back between the ticks, as the next tick will apply it.
    let view = e.entity_after(0, &set).unwrap();
    assert_eq!((view.body.p, view.body.v), (p0, v0));
    assert_ne!(
        e.entity(0).unwrap().body.p,
        p0,
        "not applied before the tick"
    );
    // In free fall with the motors stopped the acceleration is gravity alone.
    assert_eq!(
        view.linear_acceleration,
        nalgebra::Vector3::new(0.0, 0.0, -9.81)
    );
    let Tick::Stepped(o) = e.tick(&set) else {
        panic!("halted")
    };
    assert_eq!(
        o.events,
        [Event::Teleported {
            vehicle: 0,
            body: view.body
        }]
    );
    for _ in 1..500 {
        run(&mut e, &Inputs::default());
    }
    let t = 0.5;
    let p = e.output().states[0].pose.pose.position;
    let want = p0 + v0 * t + nalgebra::Vector3::new(0.0, 0.0, -0.5 * 9.81 * t * t);
    for (got, want) in [(p.x, want.x), (p.y, want.y), (p.z, want.z)] {
        assert!((got - want).abs() < 1e-9, "{got} vs {want}");
    }
}

#[test]
fn a_teleport_replayed_as_the_exact_body_it_made_is_bit_exact() {
    let config = airborne();
    let (mut a, mut b) = (node(&config), node(&config));
    let hover = Inputs::commands(vec![to(0, wire(Mode::Rates, [9.81, 0.2, 0.0, 0.1]))]);
    for _ in 0..20 {
        run(&mut a, &hover);
        run(&mut b, &hover);
    }
    let q = nalgebra::Quaternion::new(0.9, 0.1, -0.2, 0.3);
    let spin = Some(nalgebra::Vector3::new(0.0, 0.0, 1.0));
    let not_a_rotation = EntityPatch {
        orientation: Some(q),
        angular_velocity: spin,
        ..EntityPatch::default()
    };
    assert!(matches!(
        not_a_rotation.checked(true),
        Err(PatchError::Orientation(_))
    ));
    let set = one(teleport(
        0,
        EntityPatch {
            orientation: Some(q / q.norm() * 1.0005),
            angular_velocity: spin,
            ..EntityPatch::default()
        },
    ));
    // The new attitude is of unit norm and spins at 1 rad/s about the world's z.
    let view = a.entity_after(0, &set).unwrap();
    assert!((view.body.q.norm() - 1.0).abs() < 1e-15);
    let w = view.angular_velocity;
    assert!(
        (w - nalgebra::Vector3::new(0.0, 0.0, 1.0)).norm() < 1e-12,
        "{w}"
    );
    let Tick::Stepped(o) = a.tick(&set) else {
        panic!("halted")
    };
    let [Event::Teleported { vehicle, body }] = o.events[..] else {
        panic!("{:?}", o.events)
    };
    run(&mut b, &one(Input::SetBody { vehicle, body }));
    assert_eq!(a.output().states, b.output().states);
    for _ in 0..200 {
        run(&mut a, &hover);
        run(&mut b, &hover);
        assert_eq!(a.output().states, b.output().states);
    }
}

#[test]
fn a_refused_teleport_says_why() {
    let e = node(&Config::default());
    let cases = [
        (
            EntityPatch {
                position: Some(nalgebra::Vector3::new(0.0, 0.0, -1.0)),
                ..EntityPatch::default()
            },
            PatchError::BelowGround(-1.0),
        ),
        (
            EntityPatch {
                orientation: Some(nalgebra::Quaternion::new(0.0, 0.0, 0.0, 0.0)),
                ..EntityPatch::default()
            },
            PatchError::Orientation(0.0),
        ),
        (
            EntityPatch {
                velocity: Some(nalgebra::Vector3::new(f64::NAN, 0.0, 0.0)),
                ..EntityPatch::default()
            },
            PatchError::NonFinite("velocity"),
        ),
    ];
    for (patch, why) in cases {
        assert_eq!(patch.checked(true), Err(why));
    }
    // Without ground contact, below z = 0 is allowed.
    assert!(cases[0].0.checked(false).is_ok());
    assert_eq!(e.entity_after(1, &Inputs::default()), None, "no vehicle 1");
    // On the ground the acceleration is zero: the ground carries the weight.
    let before = e.entity(0).unwrap();
    assert_eq!(before.linear_acceleration, nalgebra::Vector3::zeros());
}

#[test]
fn events_at_one_boundary_apply_in_their_order() {
    let config = airborne();
    let up = || {
        teleport(
            0,
            EntityPatch {
                position: Some(nalgebra::Vector3::new(0.0, 0.0, 20.0)),
                ..EntityPatch::default()
            },
        )
    };
    let (mut a, mut b, mut reset_only, mut up_only) =
        (node(&config), node(&config), node(&config), node(&config));
    let fly = Inputs::commands(vec![to(0, wire(Mode::Rates, [12.0, 0.5, -0.2, 1.0]))]);
    for e in [&mut a, &mut b, &mut reset_only, &mut up_only] {
        for _ in 0..100 {
            run(e, &fly);
        }
    }
    let initial = node(&config).entity(0).unwrap().body;
    // A teleport then a reset: the reset wins.
    let teleport_then_reset = Inputs {
        events: vec![up(), Input::Reset(Some(0))],
    };
    assert_eq!(
        a.entity_after(0, &teleport_then_reset).unwrap().body,
        initial
    );
    run(&mut a, &teleport_then_reset);
    run(&mut reset_only, &one(Input::Reset(Some(0))));
    assert_eq!(a.output().states, reset_only.output().states);
    // A reset then a teleport: the teleport stands, from the reset state.
    let reset_then_teleport = Inputs {
        events: vec![Input::Reset(Some(0)), up()],
    };
    let view = b.entity_after(0, &reset_then_teleport).unwrap();
    assert_eq!(
        (view.body.p.z, view.body.q, view.body.v),
        (20.0, initial.q, initial.v)
    );
    run(&mut b, &reset_then_teleport);
    assert!((z(&b) - 20.0).abs() < 1e-3, "{}", z(&b));
    run(&mut up_only, &one(up()));
    assert_ne!(b.output().states, up_only.output().states, "b was reset");
    assert_eq!((a.counters().resets, b.counters().resets), (1, 1));
}

#[test]
fn a_named_fleet_reports_each_vehicle_and_one_reset_leaves_the_others() {
    let mut config = airborne();
    config.fleet.count = Some(3);
    let vehicles = VehicleSpec::fleet(&config);
    assert_eq!(vehicles[2].body_frame, "quad2/base_link");
    assert_ne!(vehicles[1].seed, vehicles[2].seed);
    let mut e = Engine::new(
        EngineSpec::node(&config, 0, "/quadsim"),
        &vehicles,
        &Inputs::default(),
    );
    let climb = Inputs::commands(vec![to(1, wire(Mode::Rates, [30.0, 0.0, 0.0, 0.0]))]);
    run(&mut e, &climb);
    for _ in 0..299 {
        run(&mut e, &Inputs::default());
    }
    let zs = |e: &Engine| {
        e.output()
            .states
            .iter()
            .map(|s| s.pose.pose.position.z)
            .collect::<Vec<_>>()
    };
    let before = zs(&e);
    assert!(before[1] > before[0] + 0.1, "{before:?}");
    run(&mut e, &one(Input::Reset(Some(1))));
    assert_eq!(e.output().events, [Event::Reset { vehicle: Some(1) }]);
    let after = zs(&e);
    assert!((after[1] - 5.0).abs() < 1e-3, "{after:?}");
    assert!(after[0] < before[0], "vehicle 0 kept falling: {after:?}");
    let d = e.report(&Health::default()).clone();
    let names: Vec<&str> = d.status.iter().map(|s| s.hardware_id.as_str()).collect();
    assert_eq!(names, ["quadsim", "quad0", "quad1", "quad2"]);
    let value = |s: usize, k: &str| {
        d.status[s]
            .values
            .iter()
            .find(|v| v.key == k)
            .map(|v| v.value.clone())
    };
    assert_eq!(value(2, "commands accepted").as_deref(), Some("1"));
    assert_eq!(value(1, "commands accepted").as_deref(), Some("0"));
    // One vehicle without a fleet: the node's status only, as before.
    assert_eq!(node(&airborne()).report(&Health::default()).status.len(), 1);
}

#[test]
fn decimated_state_topics_are_due_at_their_own_cadence() {
    let mut config = airborne();
    config.publish.rate_hz.pose = Some(100.0);
    config.publish.rate_hz.imu = Some(250.0);
    let mut e = node(&config);
    assert_eq!(e.output().state_due, [true; 4], "tick 0 has everything");
    let mut due = [0u32; 4];
    for _ in 0..1000 {
        let Tick::Stepped(o) = e.tick(&Inputs::default()) else {
            panic!("halted")
        };
        for (n, d) in due.iter_mut().zip(o.state_due) {
            *n += d as u32;
        }
    }
    assert_eq!(due, [100, 1000, 1000, 250]);
}
