//! Scenario files: the shipped NAMO offices load, mistakes are located, and
//! the hidden casters behave as Section VI describes.

use sim::Sim;
use sim::scenario::{Caster, SHIPPED, parse};

fn world(name: &str) -> Sim {
    Sim::new(sim::worlds::build(name, 0).unwrap())
}

fn pose(s: &Sim, name: &str) -> (f64, f64, f64) {
    let o = s.objects().objects.into_iter().find(|o| o.name == name).unwrap();
    (o.pose.x, o.pose.y, o.pose.theta)
}

/// Pushes `name` at `(px, py)` (object frame) with a world force for `secs`.
fn push(s: &mut Sim, name: &str, p: (f64, f64), f: (f64, f64), secs: f64) {
    for _ in 0..(secs / 0.02) as usize {
        s.apply_force(name, p.0, p.1, f.0, f.1).unwrap();
        s.step();
    }
}

#[test]
fn shipped_scenarios_load_with_their_casters() {
    for (name, text) in SHIPPED {
        let sc = parse(name, text).unwrap();
        assert_eq!(sc.spec.name, *name);
        assert_eq!(sc.goal, (3.0, 0.0));
        assert_eq!(sc.spec.boxes.len(), 2);
        let masses: Vec<f64> = sc.spec.boxes.iter().map(|b| b.mass).collect();
        assert_eq!(masses, [33.0, 38.0], "square 33 kg, rectangular 38 kg");
    }
    let exp1 = parse("x", SHIPPED[0].1).unwrap();
    assert_eq!(exp1.casters[0].1.iter().filter(|c| **c == Caster::Locked).count(), 2);
    assert_eq!(exp1.casters[1].1.iter().filter(|c| **c == Caster::Locked).count(), 1);
    let exp2 = parse("x", SHIPPED[1].1).unwrap();
    assert!(exp2.casters.iter().all(|(_, c)| c.iter().all(|c| *c == Caster::Free)));
}

#[test]
fn mistakes_are_reported_with_file_line_and_column() {
    let base = SHIPPED[0].1;
    // (the file, what the message says, what the line named contains)
    let cases = [
        (base.replace("mass: 33", "mass: heavy"), "mass", "mass: heavy"),
        (
            base.replace("casters: [locked, locked, free, free]", "casters: [locked, free]"),
            "4 casters",
            "casters:",
        ),
        (
            base.replace(
                "casters: [locked, locked, free, free]",
                "casters: [locked, broken, free, free]",
            ),
            "broken",
            "broken",
        ),
        (
            base.replace("goal: [3.0, 0.0]", "goal: [3.0, 0.0]\nspeed: 3"),
            "speed",
            "speed: 3",
        ),
        (base.replace("mass: 33", "mass: -33"), "positive", "mass: -33"),
    ];
    for (text, needle, on_line) in &cases {
        let e = parse("office.yaml", text).unwrap_err();
        let first = e.lines().next().unwrap();
        let mut parts = first.splitn(4, ':');
        assert_eq!(parts.next(), Some("office.yaml"), "{e}");
        let line: usize = parts
            .next()
            .unwrap()
            .parse()
            .unwrap_or_else(|_| panic!("no line in {e}"));
        let col: usize = parts
            .next()
            .unwrap()
            .parse()
            .unwrap_or_else(|_| panic!("no column in {e}"));
        assert!(line > 1 && col >= 1, "{e}");
        assert!(e.contains(needle), "`{needle}` not in: {e}");
        assert!(e.contains("help:"), "{e}");
        // The line named is the one with the mistake.
        let bad_line = text.lines().nth(line - 1).unwrap_or("");
        assert!(bad_line.contains(on_line), "line {line} is `{bad_line}` for {e}");
    }
}

#[test]
fn a_table_on_two_locked_casters_does_not_move_and_a_free_one_does() {
    let mut s = world("namo-exp1");
    let before = pose(&s, "square");
    push(&mut s, "square", (-0.45, 0.0), (300.0, 0.0), 2.0);
    let after = pose(&s, "square");
    assert!(
        (after.0 - before.0).abs() < 0.01 && (after.2 - before.2).abs() < 0.01,
        "{before:?} -> {after:?}"
    );
    let mut s = world("namo-exp2");
    let before = pose(&s, "square");
    push(&mut s, "square", (-0.45, 0.0), (100.0, 0.0), 1.0);
    let after = pose(&s, "square");
    assert!(after.0 - before.0 > 0.2, "a free table moves: {before:?} -> {after:?}");
}

#[test]
fn a_table_with_one_locked_wheel_turns_about_it() {
    let mut s = world("namo-exp1");
    // Pull the rectangular table's south-west corner west.
    push(&mut s, "rectangular", (-0.35, -0.7), (-30.0, 0.0), 1.5);
    let (x, y, th) = pose(&s, "rectangular");
    assert!(th < -0.1, "it turned clockwise, its south end swinging west: {th}");
    // The locked caster (-x, +y corner, at 0.9 of the half extents) stayed.
    let (cx, cy) = (-0.315, 0.63);
    let (wx, wy) = (x + th.cos() * cx - th.sin() * cy, y + th.sin() * cx + th.cos() * cy);
    let (wx0, wy0) = (-0.45 + cx, -0.6 + cy);
    assert!(
        (wx - wx0).hypot(wy - wy0) < 0.02,
        "the locked corner moved to ({wx}, {wy}) from ({wx0}, {wy0})"
    );
}

/// A scenario with the robot standing just in front of a table.
fn facing(name: &str, x: f64, y: f64) -> Sim {
    let text = SHIPPED.iter().find(|(n, _)| *n == name).unwrap().1;
    let text = text.replace(
        "robot: {start: [-3.0, 0.0, 0.0]}",
        &format!("robot: {{start: [{x}, {y}, 0.0]}}"),
    );
    Sim::new(parse(name, &text).unwrap().spec)
}

fn drive(s: &mut Sim, v: f64, secs: f64) {
    for _ in 0..(secs / 0.02) as usize {
        s.set_twist(robot_interface::Twist { v, w: 0.0 });
        s.step();
    }
}

#[test]
fn grasping_and_pulling_a_free_table_moves_it_and_the_wrists_feel_it() {
    // Exp. 2, both tables free: grippers on the rectangular table's -x face.
    let mut s = facing("namo-exp2", -1.35, -0.6);
    assert!(s.grasp("nothing").is_err());
    let g = s.grasp("rectangular").unwrap();
    assert_eq!(g.grasped.as_deref(), Some("rectangular"));
    let before = pose(&s, "rectangular");
    drive(&mut s, -0.2, 2.0);
    let after = pose(&s, "rectangular");
    assert!(
        before.0 - after.0 > 0.3,
        "the table follows the pull: {before:?} -> {after:?}"
    );
    let st = s.state();
    assert_eq!(st.grasped.as_deref(), Some("rectangular"));
    assert_eq!(st.wrist.len(), 2);
    // Pulling towards -x: the grippers pull the table along its -x.
    assert!(st.wrist.iter().all(|w| w.fx < 0.0 && w.fx > -150.0), "{:?}", st.wrist);
    s.release();
    assert!(s.state().wrist.is_empty() && s.state().grasped.is_none());
}

#[test]
fn pushing_a_locked_table_saturates_the_wrists_and_it_stays() {
    // Exp. 1: the square table's two locked casters hold.
    let mut s = facing("namo-exp1", -1.55, 0.57);
    s.grasp("square").unwrap();
    let before = pose(&s, "square");
    drive(&mut s, 0.2, 1.0);
    let after = pose(&s, "square");
    assert!((after.0 - before.0).abs() < 0.01, "{before:?} -> {after:?}");
    let st = s.state();
    assert!(
        st.wrist.iter().all(|w| w.fx > 140.0),
        "at the 150 N limit: {:?}",
        st.wrist
    );
}

#[test]
fn robots_without_arms_refuse_to_grasp() {
    let mut s = world("room");
    let e = s.grasp("box").unwrap_err();
    assert!(e.contains("no arms"), "{e}");
}

#[test]
fn the_map_gives_walls_footprints_and_the_goal() {
    let s = world("namo-exp1");
    let m = s.map();
    assert_eq!(m.goal, Some((3.0, 0.0)));
    // Four room walls and the two halves of the dividing wall.
    assert_eq!(m.walls.len(), 6);
    let names: Vec<(&str, (f64, f64))> = m.objects.iter().map(|o| (o.name.as_str(), o.half)).collect();
    assert_eq!(names, [("square", (0.45, 0.45)), ("rectangular", (0.35, 0.7))]);
    let (x0, x1, y0, y1) = m.bounds;
    assert!(x0 <= -4.0 && x1 >= 4.0 && y0 <= -2.5 && y1 >= 2.5, "{:?}", m.bounds);
    // Worlds without a task have no goal.
    assert_eq!(world("room").map().goal, None);
}

#[test]
fn a_cart_on_directional_casters_rolls_along_its_axis_only() {
    // The square table of Exp. 1 on four wheels that roll along its x.
    let text = SHIPPED[0].1.replace(
        "casters: [locked, locked, free, free]",
        "casters: [rolls_x, rolls_x, rolls_x, rolls_x]",
    );
    let sc = parse("cart.yaml", &text).unwrap();
    assert!(sc.casters[0].1.iter().all(|c| *c == Caster::RollsX));
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("cart.yaml");
    std::fs::write(&path, &text).unwrap();
    let build = || Sim::new(sim::worlds::build(path.to_str().unwrap(), 0).unwrap());
    // Along its axis (away from the wall), 60 N for half a second: it rolls.
    let mut s = build();
    let p0 = pose(&s, "square");
    push(&mut s, "square", (0.0, 0.0), (-60.0, 0.0), 0.5);
    let p1 = pose(&s, "square");
    assert!(p0.0 - p1.0 > 0.1, "rolled {:.3} m along x", p0.0 - p1.0);
    assert!((p1.1 - p0.1).abs() < 0.005, "drifted {:.3} m across", p1.1 - p0.1);
    // Across it, 200 N (more than both arms give together): it holds.
    let mut s = build();
    push(&mut s, "square", (0.0, 0.0), (0.0, 200.0), 0.5);
    let p2 = pose(&s, "square");
    assert!(
        (p2.1 - p0.1).abs() < 0.005,
        "moved {:.3} m across its wheels",
        p2.1 - p0.1
    );
    // `rolls_y` is the other way round.
    let text_y = text.replace("rolls_x", "rolls_y");
    std::fs::write(&path, &text_y).unwrap();
    let mut s = build();
    push(&mut s, "square", (0.0, 0.0), (0.0, 60.0), 0.5);
    let p3 = pose(&s, "square");
    assert!(p3.1 - p0.1 > 0.1, "rolled {:.3} m along y", p3.1 - p0.1);
}
