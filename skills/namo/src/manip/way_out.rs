//! Ways out: an object moved on its own along a twist, the robot left out
//! ([`way_out`]), which tables stand in that way ([`hemmed_by`]), and
//! whether a pivot cannot open the way at all ([`boxed_in`]).

use std::f64::consts::PI;

use super::{Belief, Scene, Search, policy, rect_at};
use crate::control::Pose;
use crate::model::Class;
use crate::regions::Rect;

/// The pose of an object at `pose` after moving for `tau` seconds with the
/// constant body twist `t` (object frame): exact, a rotation about the
/// twist's instantaneous centre, or a translation.
pub fn moved(pose: &Pose, t: [f64; 3], tau: f64) -> Pose {
    let [vx, vy, w] = t;
    let a = w * tau;
    let (dx, dy) = if w.abs() > 1e-9 {
        (
            (vx * a.sin() - vy * (1.0 - a.cos())) / w,
            (vx * (1.0 - a.cos()) + vy * a.sin()) / w,
        )
    } else {
        (vx * tau, vy * tau)
    };
    pose.compose(&Pose::new(dx, dy, a))
}

/// Where an object moving on its own along a twist ends ([`way_out`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Way {
    /// The way opens after this long (s).
    Opens(f64),
    /// It hits a wall first.
    Wall,
    /// It hits this table first (index into the scene's rectangles).
    Table(usize),
    /// Neither, within half a turn or 3 m.
    Never,
}

/// Moves obstacle `obstacle` (of `half`, at `pose`) on its own along body
/// twist `t`, the robot left out, every [`Search::check_every`] of it,
/// until the way from `scene.robot_at` to `scene.target` opens or it hits
/// a wall or a table (tables in `through` are taken away: they are to be
/// moved; tables in `past` it passes through, but they still stand in the
/// way: they are to be moved out of the poses it sweeps). Returns how it
/// ends and the poses it swept through.
#[allow(clippy::too_many_arguments)]
pub fn way_out(
    scene: &Scene<'_>,
    obstacle: usize,
    half: (f64, f64),
    pose: &Pose,
    t: [f64; 3],
    through: &[usize],
    past: &[usize],
    s: &Search,
) -> (Way, Vec<Rect>) {
    let standing: Vec<(usize, Rect)> = scene
        .rects
        .iter()
        .copied()
        .enumerate()
        .filter(|(k, _)| *k != obstacle && !through.contains(k))
        .collect();
    let fixed = scene
        .roadmap
        .free(&standing.iter().map(|(_, r)| *r).collect::<Vec<_>>());
    let rest: Vec<(usize, Rect)> = standing.into_iter().filter(|(k, _)| !past.contains(k)).collect();
    let speed = t[0].hypot(t[1]);
    let horizon = if t[2].abs() > 1e-9 {
        PI / t[2].abs()
    } else {
        3.0 / speed.max(1e-9)
    };
    let mut swept = Vec::new();
    let mut tau = s.check_every;
    while tau <= horizon {
        let o = rect_at(half, &moved(pose, t, tau));
        if scene.walls.iter().any(|w| o.overlaps(w)) {
            return (Way::Wall, swept);
        }
        if let Some((k, _)) = rest.iter().find(|(_, r)| o.overlaps(r)) {
            return (Way::Table(*k), swept);
        }
        swept.push(o);
        let free = scene.roadmap.free_with(&fixed, &o);
        if scene.roadmap.connected(&free, scene.robot_at, scene.target) {
            return (Way::Opens(tau), swept);
        }
        tau += s.check_every;
    }
    (Way::Never, swept)
}

/// Tables that stand in the way of obstacle `obstacle`'s own way out: for
/// each twist its policy proposes (believed `b`, now at `pose`), when the
/// object moving on its own ([`way_out`]) first meets another table, that
/// table is returned with the poses the object sweeps through (`(index
/// into scene.rects, rectangles)`), so it can be moved out of them first:
/// until the way opens with that table gone, or, when that table blocks
/// the way by itself (a second pivot in the same doorway), through it
/// until the way opens around it. Nothing for a twist whose way does not
/// open either way. A fixed-point table turning about its wheel into a
/// desk beside it is the common case; which tables to move is the
/// caller's.
pub fn hemmed_by(scene: &Scene<'_>, obstacle: usize, b: &Belief, pose: &Pose, s: &Search) -> Vec<(usize, Vec<Rect>)> {
    let (_, twists) = policy(b, &s.speeds);
    let mut out: Vec<(usize, Vec<Rect>)> = Vec::new();
    for t in twists {
        let (Way::Table(k), _) = way_out(scene, obstacle, b.half, pose, t, &[], &[], s) else {
            continue;
        };
        if out.iter().any(|(q, _)| *q == k) {
            continue;
        }
        // A table that separates nothing is gone once moved: the poses
        // swept until the way opens without it. One that blocks the way
        // itself still stands in it after it has made room: the poses swept
        // through it until the way opens around it.
        let without: Vec<Rect> = (0..scene.rects.len())
            .filter(|&j| j != k)
            .map(|j| scene.rects[j])
            .collect();
        let blocks = scene
            .roadmap
            .connected(&scene.roadmap.free(&without), scene.robot_at, scene.target);
        let (through, past): (&[usize], &[usize]) = if blocks { (&[], &[k]) } else { (&[k], &[]) };
        if let (Way::Opens(_), swept) = way_out(scene, obstacle, b.half, pose, t, through, past, s) {
            out.push((k, swept));
        }
    }
    out
}

/// Whether a fixed-point obstacle `obstacle` (believed `b`, at `pose`)
/// cannot open the way whatever the robot does: its only motion is the
/// turn about its wheel, and turned on its own either way it meets a wall
/// or a table for which `fixed` is true (believed static) before the way
/// opens. That settles it on the learned joint: it is boxed in. `None`
/// when a turn opens the way or meets a table that could be moved, or the
/// belief is not fixed-point (the policy's twists are not every motion of
/// the other classes); else what each way meets, once each.
pub fn boxed_in(
    scene: &Scene<'_>,
    obstacle: usize,
    b: &Belief,
    pose: &Pose,
    fixed: &[bool],
    s: &Search,
) -> Option<Vec<Way>> {
    if b.class() != Class::FixedPoint {
        return None;
    }
    let (_, twists) = policy(b, &s.speeds);
    let mut met = Vec::new();
    for t in twists {
        let (way, _) = way_out(scene, obstacle, b.half, pose, t, &[], &[], s);
        match way {
            Way::Wall => {}
            Way::Table(k) if fixed.get(k) == Some(&true) => {}
            _ => return None,
        }
        if !met.contains(&way) {
            met.push(way);
        }
    }
    Some(met)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::manip::fixtures::{exp1_pivot, locked_wheel, on_office};

    #[test]
    fn a_twist_moves_a_pose_exactly() {
        let start = Pose::new(1.0, -0.5, 0.4);
        // About a point (the anchor): it stays where it is.
        let (wx, wy, w) = (-0.3, 0.6, 0.25);
        let t = [w * wy, -w * wx, w];
        let anchor = |p: &Pose| p.compose(&Pose::new(wx, wy, 0.0));
        let end = moved(&start, t, 3.0);
        let (a, b) = (anchor(&start), anchor(&end));
        assert!((a.x - b.x).hypot(a.y - b.y) < 1e-12, "{a:?} {b:?}");
        assert!((end.theta - start.theta - 0.75).abs() < 1e-12);
        // The same as small steps of the twist.
        let mut p = start;
        for _ in 0..30_000 {
            p = p.compose(&Pose::new(t[0] * 1e-4, t[1] * 1e-4, t[2] * 1e-4));
        }
        assert!((p.x - end.x).hypot(p.y - end.y) < 1e-4, "{p:?} {end:?}");
        // A translation along the body's x.
        let end = moved(&start, [0.2, 0.0, 0.0], 2.0);
        assert!((end.x - (1.0 + 0.4 * 0.4f64.cos())).abs() < 1e-12 && (end.theta - 0.4).abs() < 1e-12);
    }

    #[test]
    fn a_table_in_the_way_a_pivot_turns_out_is_found() {
        let mut map = crate::fixtures::office();
        let mut b = Belief::prior("rectangular", (0.35, 0.7));
        b.joint = exp1_pivot();
        let pose = Pose::new(-0.45, -0.6, 0.0);
        let hemmed =
            |map: &crate::regions::Map| on_office(map, |scene| hemmed_by(scene, 1, &b, &pose, &Search::default()));
        // Exp. 1: turning about its wheel (clockwise) opens the door on
        // its own; anticlockwise it meets the wall. Nothing hems it in.
        assert!(hemmed(&map).is_empty());
        // A small table where its south end swings: that one, with the
        // poses the long table sweeps through until the door opens.
        map.obstacles.push((
            "stool".into(),
            Rect {
                x: -1.2,
                y: -1.0,
                theta: 0.0,
                hx: 0.2,
                hy: 0.2,
            },
        ));
        let found = hemmed(&map);
        assert_eq!(found.len(), 1, "{found:?}");
        let (k, swept) = &found[0];
        assert_eq!(*k, 2);
        assert!(swept.iter().any(|r| r.overlaps(&map.obstacles[2].1)));
        assert!(swept.iter().all(|r| map.walls.iter().all(|w| !r.overlaps(w))));
    }

    /// Office 032 of the sweep: two desks on locked wheels fill a 1.87 m
    /// doorway together, each blocking it by itself. The south one turned
    /// about its wheel meets the north one, and the way opens around the
    /// north one only once the south one has turned through part of it:
    /// the north desk is returned with those poses (before, a table that
    /// blocks the way itself was never returned, and the run ended
    /// `no_solution`).
    #[test]
    fn a_second_pivot_in_the_same_doorway_is_found_with_the_sweep_through_it() {
        let wall = crate::fixtures::rect;
        let (w, h) = (4.34, 2.275);
        let map = crate::regions::Map {
            bounds: (-w, w, -h, h),
            walls: vec![
                wall(0.0, h - 0.05, w, 0.05),
                wall(0.0, -h + 0.05, w, 0.05),
                wall(w - 0.05, 0.0, 0.05, h),
                wall(-w + 0.05, 0.0, 0.05, h),
                wall(0.0, -1.62, 0.05, 0.655),
                wall(0.0, 1.59, 0.05, 0.685),
            ],
            obstacles: vec![
                ("desk1".into(), wall(-0.4, 0.34, 0.3, 0.5)),
                ("table2".into(), wall(-0.39, -0.73, 0.3, 0.55)),
            ],
            radius: 0.3 + crate::regions::CLEARANCE,
        };
        let mut b = Belief::prior("table2", (0.3, 0.55));
        b.joint = locked_wheel(-0.27, -0.495);
        let pose = Pose::new(-0.39, -0.73, 0.0);
        on_office(&map, |scene| {
            // Either table alone leaves room for the robot.
            for k in 0..2 {
                let other = [scene.rects[1 - k]];
                assert!(
                    scene
                        .roadmap
                        .connected(&scene.roadmap.free(&other), scene.robot_at, scene.target)
                );
            }
            let found = hemmed_by(scene, 1, &b, &pose, &Search::default());
            assert_eq!(found.len(), 1, "{found:?}");
            let (k, swept) = &found[0];
            assert_eq!(*k, 0, "the north desk");
            assert!(swept.len() > 1, "a sweep, not one pose: {swept:?}");
            assert!(
                swept.iter().any(|r| r.overlaps(&scene.rects[0])),
                "through the north desk"
            );
            // The last pose leaves the way open around the north desk.
            let last = swept.last().unwrap();
            let free = scene.roadmap.free(&[scene.rects[0], *last]);
            assert!(scene.roadmap.connected(&free, scene.robot_at, scene.target));
        });
    }
}
