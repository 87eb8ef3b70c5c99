//! The NAMO mission end to end (Fig. 7 of the paper): `missions/namo.yaml`
//! run by the `mission` binary on the embedded simulator (lockstep), its
//! journal read back. Each experiment reaches the goal with the planner
//! calls, model updates and actions the paper reports (the one difference,
//! the square table's pull, is explained in docs/namo.md); the planner works
//! from the scenario alone, so mirrored and shifted offices and a third
//! table work too; a seed reproduces a run.

use std::path::Path;

use mission_e2e::{cdylib, free_port, mission_cmd, root};
use mission_experiments::namo::{NamoRun, analyse, last_belief, learned_joint, read_journal};

/// Runs the NAMO mission on `world` and returns what the journal says.
fn run(world: &str, seed: u64) -> (NamoRun, Vec<serde_json::Value>) {
    let dir = tempfile::tempdir().expect("temp dir");
    let journal = dir.path().join("namo.jsonl");
    let world = if world.ends_with(".yaml") {
        root().join(world).to_string_lossy().into_owned()
    } else {
        world.to_string()
    };
    let out = mission_cmd()
        .args(["--no-workspace-plugins", "--plugins"])
        .arg(cdylib("mission_plugin_namo"))
        .args([
            "run",
            "missions/namo.yaml",
            "-q",
            "--sim",
            &world,
            "--seed",
            &seed.to_string(),
        ])
        .args(["--listen", &format!("tcp/127.0.0.1:{}", free_port())])
        .arg("--journal")
        .arg(&journal)
        .output()
        .expect("mission runs");
    let events = read_journal(Path::new(&journal)).expect("a journal");
    let r = analyse(&events);
    assert!(
        r.success,
        "{world}: {} (exit {:?}): {}",
        r.outcome,
        out.status.code(),
        String::from_utf8_lossy(&out.stderr)
    );
    assert_eq!(out.status.code(), Some(0));
    (r, events)
}

fn classes(r: &NamoRun) -> Vec<String> {
    r.updates.iter().map(|(o, c)| format!("{o} {c}")).collect()
}

/// Exp. 1: the square table is static, the long one turns about a locked
/// wheel. The square pull meets unexpected force and the model update
/// says static; the planner's cached plan for the long table is next; its
/// pull turns it about the wheel, the update finds the fixed point, and a
/// rotation about it (a replan of that manipulation only) opens the way.
fn assert_exp1(r: &NamoRun) {
    assert_eq!(r.planner_calls, 2, "{r:?}");
    assert_eq!(classes(r), ["square static", "rectangular fixed_point"]);
    assert_eq!(
        r.action_names(),
        ["square pull", "rectangular pull", "rectangular rotate"]
    );
    let outcomes: Vec<&str> = r.actions.iter().map(|a| a.outcome.as_str()).collect();
    assert_eq!(outcomes, ["unexpected_force", "unexpected_force", "opened"]);
    // A failed action earns no goal bonus; the successful one does, less
    // its cost (at most alpha = 25).
    assert!(r.actions[..2].iter().all(|a| a.observed <= 0.0 && a.observed >= -25.0));
    assert!(r.actions[2].observed >= 175.0 && r.actions[2].observed <= 200.0);
    // Expected Q-values weigh the goal bonus by the Monte Carlo success.
    assert!(r.actions.iter().all(|a| a.expected > 0.0 && a.expected <= 200.0));
}

/// Exp. 2: both tables free: one planner call, no model update, the
/// square table's pull opens the way.
fn assert_exp2(r: &NamoRun) {
    assert_eq!(r.planner_calls, 1, "{r:?}");
    assert!(r.updates.is_empty(), "{r:?}");
    assert_eq!(r.action_names(), ["square pull"]);
    assert!((r.actions[0].observed - r.actions[0].expected).abs() < 10.0, "{r:?}");
}

/// Exp. 3: the square table static, the long one free: one planner call
/// (the replan after the update reuses the long table's searched plan),
/// one model update.
fn assert_exp3(r: &NamoRun) {
    assert_eq!(r.planner_calls, 1, "{r:?}");
    assert_eq!(classes(r), ["square static"]);
    assert_eq!(r.action_names(), ["square pull", "rectangular pull"]);
    assert_eq!(r.actions[1].outcome, "opened");
}

#[test]
fn experiment_1_learns_both_constraints_and_rotates_the_long_table() {
    let (r, _) = run("namo-exp1", 0);
    assert_exp1(&r);
}

#[test]
fn experiment_2_pulls_the_free_square_table() {
    assert_exp2(&run("namo-exp2", 0).0);
}

#[test]
fn experiment_3_learns_the_square_is_static_and_pulls_the_long_table() {
    assert_exp3(&run("namo-exp3", 0).0);
}

#[test]
fn mirrored_offices_give_the_same_runs() {
    assert_exp1(&run("tests/scenarios/namo-exp1-mirrored.yaml", 0).0);
    assert_exp2(&run("tests/scenarios/namo-exp2-mirrored.yaml", 0).0);
    assert_exp3(&run("tests/scenarios/namo-exp3-mirrored.yaml", 0).0);
}

#[test]
fn shifted_offices_give_the_same_runs() {
    assert_exp1(&run("tests/scenarios/namo-exp1-shifted.yaml", 0).0);
    assert_exp2(&run("tests/scenarios/namo-exp2-shifted.yaml", 0).0);
    assert_exp3(&run("tests/scenarios/namo-exp3-shifted.yaml", 0).0);
}

#[test]
fn a_third_table_behind_a_second_door_is_cleared_after_the_first() {
    let (r, _) = run("tests/scenarios/namo-three-tables.yaml", 0);
    let names = r.action_names();
    assert_eq!(names.last().map(String::as_str), Some("cart pull"), "{r:?}");
    // The first door's actions are valued through the second door: the
    // chain's expected reward is below a single door's.
    let first = r.actions[0].expected;
    let last = r.actions.last().map_or(0.0, |a| a.expected);
    assert!(first < last, "values propagate back from the goal: {first} vs {last}");
    assert!(first > 100.0);
}

/// The twists of the manipulations the mission executed, in order.
fn executed_twists(events: &[serde_json::Value]) -> Vec<(String, f64)> {
    let mut out = Vec::new();
    let mut planned = None;
    for e in events {
        if e["event"] == "blackboard_set" && e["key"] == "action" {
            planned = Some((
                e["value"]["kind"].as_str().unwrap_or_default().to_string(),
                e["value"]["twist"][2].as_f64().unwrap_or(f64::NAN),
            ));
        }
        if e["event"] == "state_exited"
            && e["skill"] == "Clear"
            && let Some(p) = planned.clone()
        {
            out.push(p);
        }
    }
    out
}

/// The fixed-point class wherever the joint lies: a long table across a
/// door, one wheel locked at each of its four corners in turn (casters at
/// 0.9 of the half extents). Each run learns the pivot within 5 cm and
/// turns the table about it out of the door, the far end swinging away
/// from the wall: clockwise about a north corner, anticlockwise about a
/// south one, the grasp on the face the robot reaches.
#[test]
fn a_pivot_at_each_corner_of_the_long_table_is_turned_out_of_the_door() {
    let wheels = sim::scenario::caster_points((0.35, 0.7));
    for (corner, wheel, turn) in [
        ("ne", wheels[0], -1.0),
        ("se", wheels[1], 1.0),
        ("nw", wheels[2], -1.0),
        ("sw", wheels[3], 1.0),
    ] {
        let (r, events) = run(&format!("tests/scenarios/namo-pivot-{corner}.yaml"), 0);
        assert_eq!(
            r.updates.last().map(|(o, c)| format!("{o} {c}")).as_deref(),
            Some("long fixed_point"),
            "{corner}: {r:?}"
        );
        let (wx, wy) = learned_joint(&events, "long").expect("a learned belief");
        let err = (wx - wheel.0).hypot(wy - wheel.1);
        assert!(err < 0.05, "{corner}: joint at ({wx:.3}, {wy:.3}), {err:.3} m off");
        let last = r.actions.last().expect("an action");
        assert_eq!(
            (last.kind.as_str(), last.outcome.as_str()),
            ("rotate", "opened"),
            "{corner}: {r:?}"
        );
        let twists = executed_twists(&events);
        let (kind, w) = twists.last().cloned().expect("a twist");
        assert_eq!(kind, "rotate");
        assert!(w * turn > 0.0, "{corner}: turned {w} rad/s, expected sign {turn}");
    }
}

/// The anisotropic class in a mission: a cart on fixed wheels that roll
/// only along the wall stands across the door. Pulled away from the door it
/// holds (static, but along one axis only); before the way is called
/// blocked the planner tries it along the other axis, the try rolls it
/// along the wall out of the door, and the update learns it anisotropic,
/// free along its y, held along its x.
#[test]
fn a_cart_on_fixed_wheels_is_learned_anisotropic_and_rolled_along_its_free_axis() {
    let (r, events) = run("tests/scenarios/namo-cart.yaml", 0);
    let classes: Vec<String> = classes(&r);
    assert_eq!(classes, ["cart static", "cart anisotropic"], "{r:?}");
    let belief = last_belief(&events, "cart").expect("a belief about the cart");
    let (mu_x, mu_y) = (
        belief["joint"]["mu_x"].as_f64().unwrap_or(0.0),
        belief["joint"]["mu_y"].as_f64().unwrap_or(1.0),
    );
    assert!(mu_y < 0.1 && mu_x > 0.3, "free along y, held along x: {mu_x} / {mu_y}");
    // Where the cart went: the last object pose Clear reported.
    let last = events
        .iter()
        .rfind(|e| e["event"] == "skill_feedback" && e["data"]["object"].is_array())
        .map(|e| e["data"]["object"].clone())
        .expect("Clear's feedback");
    let (x, y) = (last[0].as_f64().unwrap_or(0.0), last[1].as_f64().unwrap_or(0.0));
    assert!((x + 0.43).abs() < 0.05, "it did not move across its wheels: x = {x}");
    assert!((y - 0.05).abs() > 0.4, "it rolled along them out of the door: y = {y}");
    assert_eq!(r.actions.last().map(|a| a.outcome.as_str()), Some("probed"), "{r:?}");
}

/// A door two carts block together: the heavy one has no room to roll
/// along its wheels until the light one, which separates nothing, is
/// moved away; `NamoPlan` makes that room, then rolls the heavy cart out.
#[test]
fn a_table_that_hems_another_in_is_moved_first() {
    let (r, events) = run("tests/scenarios/namo-make-room.yaml", 0);
    // Room made, then the heavy cart rolled.
    assert_planned_in_order(
        &events,
        "making room: pull table2 away from desk1",
        "probing desk1 along its y",
        false,
    );
    assert_eq!(
        r.updates.last().map(|(o, c)| format!("{o} {c}")).as_deref(),
        Some("desk1 anisotropic")
    );
    assert_eq!(
        r.actions.last().map(|a| (a.object.as_str(), a.outcome.as_str())),
        Some(("desk1", "probed"))
    );
}

/// The last action executed was `(object, kind, Clear's outcome)`.
fn assert_last_action(r: &NamoRun, want: (&str, &str, &str)) {
    let last = r.actions.last().expect("an action");
    assert_eq!(
        (last.object.as_str(), last.kind.as_str(), last.outcome.as_str()),
        want,
        "{r:?}"
    );
}

/// `NamoPlan`'s messages, in order.
fn plan_messages(events: &[serde_json::Value]) -> Vec<&str> {
    events
        .iter()
        .filter(|e| e["event"] == "state_exited" && e["skill"] == "NamoPlan")
        .filter_map(|e| e["message"].as_str())
        .collect()
}

/// Some `NamoPlan` message says `first`, and a later one `then` (the last
/// such with `last_then`).
fn assert_planned_in_order(events: &[serde_json::Value], first: &str, then: &str, last_then: bool) {
    let plans = plan_messages(events);
    let a = plans.iter().position(|m| m.contains(first));
    let b = if last_then {
        plans.iter().rposition(|m| m.contains(then))
    } else {
        plans.iter().position(|m| m.contains(then))
    };
    assert!(a.is_some() && b > a, "`{first}`, then `{then}`: {plans:#?}");
}

/// The classes `object` was learned, in order.
fn classes_of<'a>(r: &'a NamoRun, object: &str) -> Vec<&'a str> {
    r.updates
        .iter()
        .filter(|(o, _)| o == object)
        .map(|(_, c)| c.as_str())
        .collect()
}

/// A desk pivoting on a locked wheel fills a doorway with a second pivot
/// table below it: no single grasp turns the desk out (the base, in its
/// door-opener stance, would run into the table below first). It is
/// turned in strokes: staged plans, each taking it part of its way out,
/// the same way round, grasped again between them, until the door is open
/// (after the last stroke, or a last rotation); only the desk is ever
/// turned, and the run reaches the goal (`run` asserts it).
#[test]
fn a_pivot_no_single_grasp_turns_out_is_turned_in_strokes() {
    let (r, events) = run("tests/scenarios/namo-pivot-strokes.yaml", 0);
    let plans = plan_messages(&events);
    let staged = plans.iter().filter(|m| m.contains("staged: rotate desk1")).count();
    assert!(staged >= 2, "at least two strokes: {plans:#?}");
    let rotations: Vec<f64> = executed_twists(&events)
        .into_iter()
        .filter(|(k, _)| k == "rotate")
        .map(|(_, w)| w)
        .collect();
    assert!(rotations.len() >= staged, "{rotations:?}");
    assert!(
        rotations.iter().all(|w| *w > 0.0),
        "every stroke turns it anticlockwise, away from the wall: {rotations:?}"
    );
    assert!(
        r.actions
            .iter()
            .filter(|a| a.kind == "rotate")
            .all(|a| a.object == "desk1"),
        "{r:?}"
    );
    let last = r.actions.last().expect("an action");
    assert_eq!((last.object.as_str(), last.kind.as_str()), ("desk1", "rotate"), "{r:?}");
}

/// A desk pivoting on a locked wheel fills a doorway, and the one way it
/// can turn out would swing its far end into a free table 0.8 m behind
/// it, which separates nothing. `NamoPlan` finds that table in the desk's
/// own way out, moves it out of the sweep, then turns the desk.
#[test]
fn a_table_in_the_way_a_pivot_turns_is_moved_out_of_it_first() {
    let (r, events) = run("tests/scenarios/namo-pivot-sweep.yaml", 0);
    // Room made, then the desk turned.
    assert_planned_in_order(
        &events,
        "table2 out of the way it turns or moves through desk1",
        "desk1 rotate",
        true,
    );
    assert_eq!(classes_of(&r, "desk1").first(), Some(&"fixed_point"));
    // Executed in that order: table2 moved, then the desk turned about its
    // wheel (the run then reaches the goal, which `run` asserts).
    let moved = r.actions.iter().position(|a| a.object == "table2");
    let turned = r
        .actions
        .iter()
        .rposition(|a| a.object == "desk1" && a.kind == "rotate");
    assert!(moved.is_some() && turned > moved, "{r:?}");
}

/// A cart on fixed wheels that roll towards and away from the wall fills
/// a doorway. Pushed across its wheels it holds (static, from one try);
/// along its wheels no one grasp opens the way (the robot cannot stand
/// behind it, and slides it from the side one arm's reach at a time), so
/// the probe along its x is a stroke. Its recording teaches the planner the
/// cart rolls along x, and a second slide opens the door.
#[test]
fn a_cart_that_can_only_be_slid_is_probed_in_strokes() {
    let (r, events) = run("tests/scenarios/namo-cart-strokes.yaml", 0);
    let plans = plan_messages(&events);
    assert!(
        plans
            .iter()
            .any(|m| m.contains("probing desk1 along its x") && m.contains("staged: slide desk1")),
        "a probe in strokes: {plans:#?}"
    );
    assert_eq!(
        r.updates.last().map(|(o, c)| format!("{o} {c}")).as_deref(),
        Some("desk1 anisotropic"),
        "{r:?}"
    );
    let belief = last_belief(&events, "desk1").expect("a belief about the cart");
    let (mu_x, mu_y) = (
        belief["joint"]["mu_x"].as_f64().unwrap_or(1.0),
        belief["joint"]["mu_y"].as_f64().unwrap_or(0.0),
    );
    assert!(mu_x < 0.1 && mu_y > 0.3, "free along x, held along y: {mu_x} / {mu_y}");
    assert_last_action(&r, ("desk1", "slide", "opened"));
}

/// A desk on a locked wheel, whose first pull turns it so little that the
/// fit calls it static (about a joint at the wheel's place), is probed
/// turning about that joint once room is made, and the turn opens the
/// door: `probed`, then learned fixed-point at the wheel.
#[test]
fn a_pivot_learned_static_from_a_short_turn_is_probed_turning_about_its_wheel() {
    let (r, events) = run("tests/scenarios/namo-pivot-short-turn.yaml", 0);
    let plans = plan_messages(&events);
    assert!(
        plans.iter().any(|m| m.contains("probing desk1 turning about")),
        "a turning probe: {plans:#?}"
    );
    assert_eq!(classes_of(&r, "desk1"), ["static", "fixed_point"], "{r:?}");
    let wheel = sim::scenario::caster_points((0.375, 0.775))[3];
    let (wx, wy) = learned_joint(&events, "desk1").expect("a learned belief");
    assert!((wx - wheel.0).hypot(wy - wheel.1) < 0.05, "joint at ({wx:.3}, {wy:.3})");
    assert_last_action(&r, ("desk1", "rotate", "probed"));
}

/// A heavy desk on a locked wheel whose straight pulls only turn it a few
/// milliradians (office 133 of the sweep): before, both pulls were learned
/// `static` about no point and the mission ended `no_solution`. Now the
/// small turn places the wheel, the cart in the way of the desk's turn is
/// moved out of it, and the desk is probed turning about the wheel: the
/// door opens, the desk is learned a fixed point at its wheel.
#[test]
fn a_pivot_held_by_straight_pulls_is_placed_by_its_small_turn_and_turned() {
    let (r, events) = run("tests/scenarios/namo-pivot-held-pull.yaml", 0);
    // Room made, then the desk turned.
    assert_planned_in_order(
        &events,
        "making room: pull table2 out of the way it turns or moves through desk1",
        "probing desk1 turning about",
        false,
    );
    assert_eq!(classes_of(&r, "desk1"), ["static", "static", "fixed_point"], "{r:?}");
    let wheel = sim::scenario::caster_points((0.35, 0.6))[1];
    let (wx, wy) = learned_joint(&events, "desk1").expect("a learned belief");
    assert!((wx - wheel.0).hypot(wy - wheel.1) < 0.05, "joint at ({wx:.3}, {wy:.3})");
    assert_last_action(&r, ("desk1", "rotate", "probed"));
}

/// Two pivots filling one doorway (office 032 of the sweep), each in the
/// other's way: before, the mission ended `no_solution` with the north
/// desk called boxed in by the south one. Now the north desk is turned
/// out of the way the south one turns through, and the south one, turned
/// about its wheel, opens the door; both are learned fixed points at their
/// wheels.
#[test]
fn two_pivots_filling_a_doorway_are_turned_in_turn() {
    let (r, events) = run("tests/scenarios/namo-two-pivots.yaml", 0);
    // The north desk turned out of the way, then the south one.
    let made_room = "making room: rotate desk1 out of the way it turns or moves through table2";
    assert_planned_in_order(&events, made_room, "table2 rotate", false);
    let wheels = sim::scenario::caster_points((0.3, 0.5));
    let (wx, wy) = learned_joint(&events, "desk1").expect("a learned belief");
    assert!(
        (wx - wheels[2].0).hypot(wy - wheels[2].1) < 0.05,
        "desk1 joint at ({wx:.3}, {wy:.3})"
    );
    let wheels = sim::scenario::caster_points((0.3, 0.55));
    let (wx, wy) = learned_joint(&events, "table2").expect("a learned belief");
    assert!(
        (wx - wheels[3].0).hypot(wy - wheels[3].1) < 0.05,
        "table2 joint at ({wx:.3}, {wy:.3})"
    );
    assert_eq!(
        r.updates.last().map(|(o, c)| format!("{o} {c}")).as_deref(),
        Some("table2 fixed_point")
    );
    // Office 022: the north desk can get only 2 cm clear of the sweep the
    // south one turns through; before, `no_solution`.
    let (r, events) = run("tests/scenarios/namo-two-pivots-tight.yaml", 0);
    assert_planned_in_order(&events, made_room, "table2 rotate", true);
    assert_last_action(&r, ("table2", "rotate", "opened"));
}

#[test]
fn the_same_seed_gives_the_same_journal_outcomes() {
    let outcomes = |events: &[serde_json::Value]| -> Vec<(String, String)> {
        events
            .iter()
            .filter(|e| e["event"] == "state_exited")
            .map(|e| (e["state"].to_string(), e["outcome"].to_string()))
            .collect()
    };
    let (a, ea) = run("namo-exp1", 7);
    let (b, eb) = run("namo-exp1", 7);
    assert_eq!(outcomes(&ea), outcomes(&eb));
    assert_eq!(a.action_names(), b.action_names());
    for (x, y) in a.actions.iter().zip(&b.actions) {
        assert_eq!(x.expected, y.expected);
    }
}

#[test]
fn experiment_1_holds_for_other_seeds() {
    // The seed drives the planner's Monte Carlo samples and the wrist noise.
    for seed in [2, 3] {
        assert_exp1(&run("namo-exp1", seed).0);
    }
}

/// Runs the one-action fixture with `--set` values; returns Clear's outcome.
fn clear_once(world: &str, sets: &[&str]) -> String {
    let dir = tempfile::tempdir().expect("temp dir");
    let journal = dir.path().join("clear.jsonl");
    let mut c = mission_cmd();
    c.args(["--no-workspace-plugins", "--plugins"])
        .arg(cdylib("mission_plugin_namo"))
        .args(["run", "tests/missions/valid-namo-clear.yaml", "-q", "--sim", world])
        .args(["--listen", &format!("tcp/127.0.0.1:{}", free_port())])
        .arg("--journal")
        .arg(&journal);
    for s in sets {
        c.args(["--set", s]);
    }
    let out = c.output().expect("mission runs");
    let events = read_journal(&journal).expect("a journal");
    let clear: Vec<&serde_json::Value> = events
        .iter()
        .filter(|e| e["event"] == "state_exited" && e["skill"] == "Clear")
        .collect();
    assert_eq!(
        clear.len(),
        1,
        "exit {:?}: {}",
        out.status.code(),
        String::from_utf8_lossy(&out.stderr)
    );
    // Clear always leaves its recording for UpdateModel.
    let data = events
        .iter()
        .rev()
        .find(|e| e["event"] == "blackboard_set" && e["key"] == "data")
        .expect("the recording is on the blackboard");
    assert!(data["value"]["poses"].as_array().is_some_and(|p| p.len() > 10));
    clear[0]["outcome"].as_str().unwrap_or_default().to_string()
}

#[test]
fn clear_ends_with_each_of_its_outcomes() {
    // The static square table: the force threshold trips.
    assert_eq!(clear_once("namo-exp1", &[]), "unexpected_force");
    // The same with a threshold it cannot reach: nothing moves, a stall.
    assert_eq!(clear_once("namo-exp1", &["threshold=1000"]), "stalled");
    // A free table, the opening seen.
    assert_eq!(clear_once("namo-exp2", &[]), "opened");
    // The same without opening checks: the plan runs out.
    assert_eq!(
        clear_once("namo-exp2", &["check_every=1000", "check_at_opening=false"]),
        "timeout"
    );
    // With the check at the predicted opening alone, the opening is seen.
    assert_eq!(clear_once("namo-exp2", &["check_every=1000"]), "opened");
}
