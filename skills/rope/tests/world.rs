//! The rope world behaves as the seed's setup does: the rope stays where it is
//! put, the gripper moves `p_0` as eq. (14) says, smoothly and within its working
//! area, and the state of eq. (13) is what the camera sees.

use rope::{Action, RopeParams, RopeWorld};

fn quiet() -> RopeParams {
    RopeParams {
        detection_noise: 0.0,
        ..RopeParams::default()
    }
}

fn dist(a: [f64; 2], b: [f64; 2]) -> f64 {
    (a[0] - b[0]).hypot(a[1] - b[1])
}

#[test]
fn the_rope_starts_straight_and_stays_where_it_is_put() {
    let mut w = RopeWorld::new(&quiet(), 1).expect("world");
    let start = w.control_points();
    assert_eq!(start.len(), 10);
    for (i, p) in start.iter().enumerate() {
        let want = [0.5 + i as f64 / 9.0, 0.0];
        assert!(dist(*p, want) < 1e-6, "control point {i} at {p:?}, expected {want:?}");
    }
    w.wait(2.0);
    for (i, (a, b)) in start.iter().zip(w.control_points()).enumerate() {
        assert!(dist(*a, b) < 1e-3, "control point {i} drifted from {a:?} to {b:?}");
    }
}

#[test]
fn a_translation_moves_the_end_and_the_table_holds_the_rest() {
    let mut w = RopeWorld::new(&quiet(), 1).expect("world");
    let before = w.control_points();
    // 9 cm sideways (θ = π/2 from the heading +x is +y).
    let m = w.act(Action {
        r: 0.09,
        theta: std::f64::consts::FRAC_PI_2,
        phi: 0.0,
    });
    assert!(!m.clipped);
    let g = w.gripper();
    assert!(dist([g[0], g[1]], [0.0, 0.09]) < 1e-9, "gripper at {g:?}");
    let after = w.control_points();
    assert!(dist(after[0], [0.5, 0.09]) < 2e-3, "p0 at {:?}", after[0]);
    let moved: Vec<f64> = before.iter().zip(&after).map(|(a, b)| dist(*a, *b)).collect();
    assert!(
        moved[9] < 0.5 * moved[0],
        "the free end moved {:.3} m, p0 {:.3} m",
        moved[9],
        moved[0]
    );
    // The chain holds together: consecutive points stay one segment apart.
    let line = w.polyline();
    for pair in line.windows(2) {
        let l = dist(pair[0], pair[1]);
        assert!((l - 0.05).abs() < 1e-3, "a segment is {l} m long");
    }
    // Joint integrity at the tie: p0 is the handle's end.
    let h = w.params().handle;
    let end = [g[0] + h * g[2].cos(), g[1] + h * g[2].sin()];
    assert!(
        dist(end, after[0]) < 2e-3,
        "p0 {:?} is off the handle's end {end:?}",
        after[0]
    );
}

#[test]
fn a_rotation_swings_the_end_on_a_circle_and_bends_the_rope() {
    let mut w = RopeWorld::new(&quiet(), 1).expect("world");
    let m = w.act(Action {
        r: 0.0,
        theta: 0.0,
        phi: 0.6,
    });
    assert!(!m.clipped);
    let p = w.control_points();
    let want = [0.5 * 0.6f64.cos(), 0.5 * 0.6f64.sin()];
    assert!(dist(p[0], want) < 3e-3, "p0 at {:?}, expected {want:?}", p[0]);
    // Friction holds the far part back: the rope bends rather than turning rigidly.
    let rigid = [1.5 * 0.6f64.cos(), 1.5 * 0.6f64.sin()];
    assert!(
        dist(p[9], rigid) > 0.2,
        "the rope turned like a stick: free end at {:?}",
        p[9]
    );
}

#[test]
fn motions_are_smooth_and_bounded_in_speed() {
    let params = quiet();
    let mut w = RopeWorld::new(&params, 1).expect("world");
    let m = w.act(Action {
        r: -0.09,
        theta: 0.3,
        phi: -1.2,
    });
    assert!(
        m.peak_gripper_speed <= params.linear_speed * 1.01,
        "gripper at {} m/s",
        m.peak_gripper_speed
    );
    let end_limit = params.linear_speed.max(params.handle * params.angular_speed);
    assert!(m.peak_end_speed <= end_limit * 1.02, "p0 at {} m/s", m.peak_end_speed);
    // A 9 cm translation at 0.1 m/s peak and a 1.2 rad turn at 0.5 rad/s peak take
    // π/2 times their distance over the peak speed each, then the settling time.
    let expected = std::f64::consts::FRAC_PI_2 * (0.09 / 0.1 + 1.2 / 0.5) + params.settle;
    assert!(
        (m.duration - expected).abs() < 0.02,
        "took {} s, expected {expected}",
        m.duration
    );
}

#[test]
fn the_working_area_bounds_the_gripper_and_out_of_range_actions_are_bounded() {
    let params = quiet();
    let mut w = RopeWorld::new(&params, 1).expect("world");
    let mut clipped = false;
    for _ in 0..5 {
        let m = w.act(Action {
            r: 0.5,
            theta: std::f64::consts::PI,
            phi: 3.0,
        });
        assert!(m.executed.r.abs() <= params.max_translation + 1e-12);
        assert!(m.executed.phi.abs() <= params.max_rotation + 1e-12);
        clipped |= m.clipped;
        let g = w.gripper();
        assert!(
            g[0].hypot(g[1]) <= params.area_radius + 1e-9,
            "gripper left the area: {g:?}"
        );
        assert!(
            g[2].abs() <= params.area_rotation + 1e-9,
            "gripper turned past the area: {g:?}"
        );
    }
    assert!(clipped);
    let g = w.gripper();
    assert!(
        (g[2] - params.area_rotation).abs() < 1e-9,
        "rotation should sit at the bound: {g:?}"
    );
}

#[test]
fn the_state_is_eq_13_and_the_camera_noise_is_as_configured() {
    let mut w = RopeWorld::new(&quiet(), 1).expect("world");
    let s = w.observe();
    assert_eq!(s.len(), 21);
    assert_eq!(s.len(), w.params().state_dim());
    assert!(
        (s[0] - 0.5).abs() < 1e-6 && s[1].abs() < 1e-6,
        "l0, θ0 = {}, {}",
        s[0],
        s[1]
    );
    for i in 1..10 {
        assert!((s[2 * i] - i as f64 / 9.0).abs() < 1e-6 && s[2 * i + 1].abs() < 1e-6);
    }
    assert_eq!(s[20], 0.0, "d at home");

    let noisy = RopeParams::default();
    let mut a = RopeWorld::new(&noisy, 7).expect("world");
    let mut b = RopeWorld::new(&noisy, 7).expect("world");
    assert_eq!(a.observe(), b.observe(), "the same seed sees the same");
    let truth = a.control_points();
    let n = 400;
    let mut sq = 0.0;
    for _ in 0..n {
        for (p, t) in a.detect().iter().zip(&truth) {
            sq += (p[0] - t[0]).powi(2) + (p[1] - t[1]).powi(2);
        }
    }
    let sd = (sq / (n * 2 * truth.len()) as f64).sqrt();
    assert!(
        (sd - noisy.detection_noise).abs() < 0.1 * noisy.detection_noise,
        "noise sd {sd}"
    );
}

#[test]
fn bad_parameters_are_reported_by_name() {
    for (params, name) in [
        (
            RopeParams {
                segments: 1,
                ..RopeParams::default()
            },
            "segments",
        ),
        (
            RopeParams {
                length: -1.0,
                ..RopeParams::default()
            },
            "length",
        ),
        (
            RopeParams {
                table_friction: f64::NAN,
                ..RopeParams::default()
            },
            "table_friction",
        ),
        (
            RopeParams {
                control_points: 1,
                ..RopeParams::default()
            },
            "control_points",
        ),
        (
            RopeParams {
                dt: 0.1,
                ..RopeParams::default()
            },
            "dt",
        ),
    ] {
        let err = RopeWorld::new(&params, 0).expect_err("a bad parameter");
        assert!(err.contains(name), "{err}");
    }
}

#[test]
fn a_bent_start_lies_on_an_arc_and_stays_bent() {
    let c = 1.5;
    let mut w = RopeWorld::new(
        &RopeParams {
            start_curvature: c,
            ..quiet()
        },
        1,
    )
    .expect("world");
    // The rope continues the handle: an arc of curvature c from (0.5, 0) tangent to +x.
    let on_arc = |s: f64| [0.5 + (c * s).sin() / c, (1.0 - (c * s).cos()) / c];
    let start = w.control_points();
    for (i, p) in start.iter().enumerate() {
        let want = on_arc(i as f64 / 9.0);
        assert!(dist(*p, want) < 0.01, "control point {i} at {p:?}, expected {want:?}");
    }
    // Its straight rest shape pulls it back a little until friction holds it.
    w.wait(2.0);
    let settled = w.control_points();
    for (i, (a, b)) in start.iter().zip(&settled).enumerate() {
        assert!(
            dist(*a, *b) < 0.01,
            "control point {i} straightened from {a:?} to {b:?}"
        );
    }
    w.wait(2.0);
    for (i, (a, b)) in settled.iter().zip(w.control_points()).enumerate() {
        assert!(dist(*a, b) < 1e-3, "control point {i} still creeps: {a:?} to {b:?}");
    }
}

#[test]
fn a_motion_can_be_run_a_period_at_a_time_and_ends_where_act_ends() {
    let a = Action {
        r: 0.06,
        theta: 0.7,
        phi: -0.5,
    };
    let mut whole = RopeWorld::new(&quiet(), 1).expect("world");
    let motion = whole.act(a);
    let mut stepped = RopeWorld::new(&quiet(), 1).expect("world");
    let mut plan = stepped.plan(a, quiet().settle);
    assert!(plan.moving());
    let mut periods = 0;
    while !stepped.advance(&mut plan, 10) {
        periods += 1;
        assert!(periods < 10_000, "the motion never ends");
    }
    assert!(!plan.moving());
    assert_eq!(plan.motion(), motion);
    assert_eq!(stepped.gripper(), whole.gripper());
    for (p, q) in stepped.control_points().iter().zip(whole.control_points()) {
        assert!(dist(*p, q) < 1e-9);
    }
    assert!((stepped.time() - whole.time()).abs() < 1e-9);
}
