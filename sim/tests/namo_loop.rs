//! Part 1 end to end, in process: the whole-body controller drives the
//! simulated robot (base twist and gripper twists, as a skill would over the
//! robot interface), the hidden casters of the ground truth push back, and
//! the learner identifies the table's constraint from what the robot
//! recorded: tracked object poses and its own wrist forces.

use namo::control::{Config, Pose, WholeBody};
use namo::learn::{Options, Recording, identify};
use namo::model::{Class, Wrench};
use robot_interface::{GripperTwists, Twist};
use sim::Sim;
use sim::scenario::{SHIPPED, parse};

fn facing(name: &str, x: f64, y: f64) -> Sim {
    let text = SHIPPED.iter().find(|(n, _)| *n == name).unwrap().1;
    let text = text.replace(
        "robot: {start: [-3.0, 0.0, 0.0]}",
        &format!("robot: {{start: [{x}, {y}, 0.0]}}"),
    );
    Sim::new(parse(name, &text).unwrap().spec)
}

fn object(s: &Sim, name: &str) -> Pose {
    let o = s.objects().objects.into_iter().find(|o| o.name == name).unwrap();
    Pose::new(o.pose.x, o.pose.y, o.pose.theta)
}

/// Grasps `table`, pulls it for 4 s (back and to the side, turning left
/// then right) with the whole-body controller, and returns the recording.
fn pull(s: &mut Sim, table: &str) -> Recording {
    let g = s.grasp(table).unwrap();
    let points = [g.points[0], g.points[1]];
    let st = s.state();
    let base = Pose::new(st.pose.x, st.pose.y, st.pose.theta);
    let mut wb = WholeBody::new(
        base,
        object(s, table),
        points.map(|(x, y)| Pose::new(x, y, 0.0)),
        Config::default(),
    );
    let dt = 0.02;
    let half = s.spec().boxes.iter().find(|b| b.name == table).unwrap().half;
    let start = object(s, table);
    let mut poses = vec![(start.x, start.y, start.theta)];
    let mut wrenches = Vec::new();
    for i in 0..200 {
        let t = i as f64 * dt;
        let w = if t > 2.6 {
            -0.25
        } else if t > 1.3 {
            0.25
        } else {
            0.0
        };
        let cmd = wb.step([-0.2, -0.1, w], dt);
        s.set_twist(Twist { v: cmd.v, w: cmd.w });
        s.set_grippers(GripperTwists {
            left: cmd.left,
            right: cmd.right,
        });
        s.step();
        let st = s.state();
        wb.base = Pose::new(st.pose.x, st.pose.y, st.pose.theta);
        let o = object(s, table);
        // The wrists read object-frame forces; the learner takes them in
        // the world frame at the grasp points.
        let (c, sn) = (o.theta.cos(), o.theta.sin());
        wrenches.push(
            st.wrist
                .iter()
                .zip(points)
                .map(|(r, (px, py))| Wrench {
                    px,
                    py,
                    fx: c * r.fx - sn * r.fy,
                    fy: sn * r.fx + c * r.fy,
                })
                .collect(),
        );
        poses.push((o.x, o.y, o.theta));
    }
    Recording {
        half,
        dt,
        poses,
        wrenches,
    }
}

#[test]
fn a_free_table_is_learned_as_unconstrained() {
    let mut s = facing("namo-exp2", -1.35, -0.6);
    let rec = pull(&mut s, "rectangular");
    let moved = (rec.poses.last().unwrap().0 - rec.poses[0].0).abs();
    assert!(moved > 0.4, "the controller pulled the table: {moved} m");
    let e = identify(&rec, &Options::default()).unwrap();
    assert_eq!(e.class, Class::Unconstrained, "{e:?}");
    assert!((e.mass - 38.0).abs() < 8.0, "mass {:.1} (truth 38)", e.mass);
}

#[test]
fn a_table_with_a_locked_wheel_is_learned_as_a_fixed_point_at_that_wheel() {
    // Exp. 1: the rectangular table's locked wheel is at its -x, +y corner.
    let mut s = facing("namo-exp1", -1.35, -0.6);
    let rec = pull(&mut s, "rectangular");
    let turned = (rec.poses.last().unwrap().2 - rec.poses[0].2).abs();
    assert!(turned > 0.05, "the table turned about its wheel: {turned} rad");
    let e = identify(&rec, &Options::default()).unwrap();
    assert_eq!(
        e.class,
        Class::FixedPoint,
        "{e:?}; still point {:?}",
        namo::learn::still_point(&rec.poses)
    );
    let (wx, wy) = (-0.315, 0.63);
    let d = (e.joint.wx - wx).hypot(e.joint.wy - wy);
    assert!(
        d < 0.1,
        "joint at ({:.2}, {:.2}), the wheel at ({wx}, {wy})",
        e.joint.wx,
        e.joint.wy
    );
}
