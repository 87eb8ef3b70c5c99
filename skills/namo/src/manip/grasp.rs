//! Grasps and stances (Fig. 4): grasp points from a grasp angle at the
//! centre of mass, where the base stands to hold them (turned for a door
//! stance, stepped in when hemmed in from behind), which stances are
//! clear, and which tables stand where the robot would stand.

use serde::{Deserialize, Serialize};

use super::{Belief, Scene, Search, policy, wrap};
use crate::control::{Config, Pose};
use crate::model::Class;
use crate::regions::Rect;

/// A grasp: both grippers on one face, the base facing it.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Grasp {
    /// The grasp angle at the centre of mass (object frame, rad).
    pub angle: f64,
    /// The base's turn from facing the face square on (rad).
    #[serde(default)]
    pub yaw: f64,
    /// How much nearer the face than its rest distance the base stands
    /// (m): a stance hemmed in from behind steps in, the grippers nearer
    /// the body but still in their workspace.
    #[serde(default)]
    pub nearer: f64,
    /// Outward normal of the held face (object frame).
    pub normal: (f64, f64),
    /// Grasp points of the left and right gripper (object frame).
    pub points: [(f64, f64); 2],
    /// Where the base stands to grasp (world).
    pub base: Pose,
}

/// Robot geometry the planner needs.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Robot {
    /// Footprint radius (m).
    pub radius: f64,
    /// Forward offset of the grippers at rest (m).
    pub reach: f64,
    /// Lateral offset of each gripper at rest (m).
    pub spread: f64,
    /// Grasp stand-off: how far in front of the face the base's grippers
    /// rest before they close (m).
    pub standoff: f64,
    /// Force cap of each gripper (N).
    pub max_force: f64,
    /// Controller settings.
    pub config: Config,
}

impl Default for Robot {
    fn default() -> Self {
        let config = Config::default();
        let c = config.workspace.centre(true);
        Self {
            radius: 0.3,
            reach: c.0,
            spread: c.1,
            standoff: 0.02,
            max_force: 150.0,
            config,
        }
    }
}

/// Boundary point of a `half`-sized rectangle at `angle` from its centre,
/// and the outward normal of the face it lies on.
pub fn boundary(half: (f64, f64), angle: f64) -> ((f64, f64), (f64, f64)) {
    let (c, s) = (angle.cos(), angle.sin());
    let tx = if c.abs() > 1e-12 {
        half.0 / c.abs()
    } else {
        f64::INFINITY
    };
    let ty = if s.abs() > 1e-12 {
        half.1 / s.abs()
    } else {
        f64::INFINITY
    };
    if tx <= ty {
        ((half.0 * c.signum(), tx * s), (c.signum(), 0.0))
    } else {
        ((ty * c, half.1 * s.signum()), (0.0, s.signum()))
    }
}

/// The grasp at `angle` on an object of `half` at `pose`: the boundary
/// point, moved along its face so both grippers fit on it, with the base
/// standing off the face. `None` when the face is too short for the
/// grippers.
pub fn grasp_at(half: (f64, f64), pose: &Pose, angle: f64, robot: &Robot) -> Option<Grasp> {
    grasp_yawed(half, pose, angle, robot, 0.0)
}

/// As [`grasp_at`], the base turned by `yaw` from facing the face square
/// on (the grasp midpoint still at the middle of the grippers' reach).
pub fn grasp_yawed(half: (f64, f64), pose: &Pose, angle: f64, robot: &Robot, yaw: f64) -> Option<Grasp> {
    grasp_placed(half, pose, angle, robot, yaw, 0.0)
}

/// As [`grasp_yawed`], the base standing `nearer` (m) closer to the face
/// than at rest (see [`Grasp::nearer`]).
pub fn grasp_placed(half: (f64, f64), pose: &Pose, angle: f64, robot: &Robot, yaw: f64, nearer: f64) -> Option<Grasp> {
    let ((bx, by), n) = boundary(half, angle);
    // Along the face: its tangent t, the left of a robot facing -n.
    let t = (n.1, -n.0);
    let face_half = if n.0 != 0.0 { half.1 } else { half.0 };
    // On a face shorter than the grippers' rest spread (a cart's end) the
    // grippers close in, 3 cm from its corners, down to 10 cm from the
    // middle each (their workspace starts at 5 cm).
    let spread = robot.spread.min(face_half - 0.03).min(yawed_spread(robot, yaw));
    if spread < MIN_SPREAD {
        return None;
    }
    let room = face_half - spread;
    let along = bx * t.0 + by * t.1;
    let s = along.clamp(-room.max(0.0), room.max(0.0));
    let (cx, cy) = (bx - along * t.0 + s * t.0, by - along * t.1 + s * t.1);
    let points = [
        (cx + spread * t.0, cy + spread * t.1),
        (cx - spread * t.0, cy - spread * t.1),
    ];
    let heading = (-n.1).atan2(-n.0) + yaw;
    let d = robot.reach + robot.standoff - nearer;
    let base_o = Pose::new(cx - d * heading.cos(), cy - d * heading.sin(), heading);
    Some(Grasp {
        angle,
        yaw,
        nearer,
        normal: n,
        points,
        base: pose.compose(&base_o),
    })
}

/// How far inside the workspace's bounds a yawed grasp puts the grippers
/// (m): the turn's relative heading drifts a little.
const YAW_MARGIN: f64 = 0.03;

/// The widest gripper spread (half the distance between the grippers, m)
/// of a base turned by `yaw` from the face: both grippers lie on the face,
/// either side of the workspace's middle, and a turned base sees them one
/// nearer and one farther, so the spread shrinks until both are
/// [`YAW_MARGIN`] inside the workspace's reach. (Turning brings the
/// grippers nearer the body's midline, never past the far lateral bound;
/// the near one is [`max_yaw`]'s.)
fn yawed_spread(robot: &Robot, yaw: f64) -> f64 {
    let ws = robot.config.workspace;
    let fore = 0.5 * (ws.x.1 - ws.x.0) - YAW_MARGIN;
    let s = yaw.sin().abs();
    if s > 1e-9 { fore / s } else { f64::INFINITY }
}

/// The largest yaw of a grasp's base from its face at which both
/// grippers, at most `spread` from the middle each (the face's room),
/// stay [`YAW_MARGIN`] inside the workspace: about 70 degrees for the
/// default robot on a long face; beyond it the grippers, turned almost in
/// line with the base, come too close to the body.
fn max_yaw(robot: &Robot, spread: f64) -> f64 {
    let ws = robot.config.workspace;
    let fore = 0.5 * (ws.x.1 - ws.x.0) - YAW_MARGIN;
    let near = ws.y.0 + YAW_MARGIN;
    // spread sin(yaw) <= fore (the spread shrinks to it) and then
    // spread cos(yaw) >= near.
    fore.atan2(near).min((near / spread.max(near)).acos())
}

/// A door stance turned more than this (degrees) is offered turned this
/// far too (see [`candidate_grasps`]).
const WIDE_YAW: f64 = 50.0;

/// How much nearer its face a hemmed-in stance steps (m): the grippers
/// then rest 0.1 m nearer the body than the workspace's middle, still
/// 0.15 m inside its near bound.
const NEARER: f64 = 0.1;

/// The narrowest gripper spread of a grasp (m from the middle, each).
const MIN_SPREAD: f64 = 0.1;

/// The base yaw for turning an object about `anchor` (object frame) from
/// grasp `g`: the base heading perpendicular to the line from the anchor
/// to its axle, so the robot and the object can turn about the anchor as
/// one rigid body (a door opener's stance; a differential drive cannot
/// move sideways). Limited to [`max_yaw`] (about 70 degrees), where the
/// grippers, closed in to [`yawed_spread`], stay in reach; 0 when the
/// anchor is too close.
pub fn door_yaw(g: &Grasp, anchor: (f64, f64), robot: &Robot) -> f64 {
    let c = (
        0.5 * (g.points[0].0 + g.points[1].0),
        0.5 * (g.points[0].1 + g.points[1].1),
    );
    let r = (c.0 - anchor.0, c.1 - anchor.1);
    let big_r = r.0.hypot(r.1);
    let d = robot.reach + robot.standoff;
    if big_r <= d {
        return 0.0;
    }
    let alpha = (d / big_r).acos();
    let m = (-g.normal.1).atan2(-g.normal.0);
    let ra = r.1.atan2(r.0);
    let yaw = [ra + alpha, ra - alpha]
        .map(|h| wrap(h - m))
        .into_iter()
        .min_by(|a, b| a.abs().total_cmp(&b.abs()))
        .unwrap_or(0.0);
    let spread = 0.5 * (g.points[0].0 - g.points[1].0).hypot(g.points[0].1 - g.points[1].1);
    let m = max_yaw(robot, spread);
    yaw.clamp(-m, m)
}

/// The grasps worth trying on an object believed `b` at `pose`: the
/// policy's angles (in a staged search, five more along every face: a
/// stroke may start from any stance, since a turn half done leaves the far
/// ends against a wall or the next table), the base turned for a door
/// stance on a fixed point (clamping onto a face maps several angles to
/// one stance: see [`same_stance`]).
pub(crate) fn candidate_grasps(b: &Belief, pose: &Pose, robot: &Robot, s: &Search) -> Vec<Grasp> {
    let (mut angles, _) = policy(b, &s.speeds);
    if s.staged {
        for (n, t, face, len) in [
            ((1.0, 0.0), (0.0, 1.0), b.half.0, b.half.1),
            ((-1.0, 0.0), (0.0, 1.0), b.half.0, b.half.1),
            ((0.0, 1.0), (1.0, 0.0), b.half.1, b.half.0),
            ((0.0, -1.0), (1.0, 0.0), b.half.1, b.half.0),
        ] {
            for f in [-0.6, -0.3, 0.0, 0.3, 0.6] {
                let p: (f64, f64) = (n.0 * face + f * len * t.0, n.1 * face + f * len * t.1);
                let ang = p.1.atan2(p.0);
                if angles.iter().all(|x| wrap(x - ang).abs() > 1e-6) {
                    angles.push(ang);
                }
            }
        }
    }
    let mut grasps: Vec<Grasp> = Vec::new();
    for a in angles {
        let Some(g) = grasp_at(b.half, pose, a, robot) else {
            continue;
        };
        if b.class() != Class::FixedPoint {
            grasps.push(g);
            continue;
        }
        // The door stance, and where it turns the base past
        // [`WIDE_YAW`], that yaw too: a stance so turned stands farther
        // to the side (often in a wall or by the next table), and one
        // turned less still carries the object part of the way.
        let yaw = door_yaw(&g, (b.joint.wx, b.joint.wy), robot);
        let wide = WIDE_YAW.to_radians();
        let yaws = if yaw.abs() > wide {
            vec![yaw.clamp(-wide, wide), yaw]
        } else {
            vec![yaw]
        };
        for yaw in yaws {
            grasps.push(grasp_yawed(b.half, pose, a, robot, yaw).unwrap_or(g));
        }
    }
    grasps
}

/// Grasp `g` of an object of `half` at `pose` with a clear stance
/// ([`stance_clear`]): `g` itself, or, when its stance is too close to a
/// wall or a table behind it, its base stepped [`NEARER`] the face;
/// `None` when neither is clear.
pub(crate) fn stepped_in(scene: &Scene<'_>, half: (f64, f64), pose: &Pose, robot: &Robot, g: Grasp) -> Option<Grasp> {
    if stance_clear(scene, (g.base.x, g.base.y), robot) {
        return Some(g);
    }
    grasp_placed(half, pose, g.angle, robot, g.yaw, NEARER).filter(|n| stance_clear(scene, (n.base.x, n.base.y), robot))
}

/// Whether grasp `g`'s stance is within 5 cm and 0.05 rad of one in `gs`.
pub(crate) fn same_stance(gs: &[Grasp], g: &Grasp) -> bool {
    gs.iter()
        .any(|h| (h.base.x - g.base.x).hypot(h.base.y - g.base.y) < 0.05 && (h.base.theta - g.base.theta).abs() < 0.05)
}

/// Whether the base can stand at `at`: a centimetre to spare beyond the
/// footprint from every wall and table (`GetGraspPoint` checks the stance
/// again on the object where it stands then, and a stance at exactly the
/// footprint's distance from a wall passes one check and fails the other).
fn stance_clear(scene: &Scene<'_>, at: (f64, f64), robot: &Robot) -> bool {
    scene
        .walls
        .iter()
        .chain(scene.rects)
        .all(|w| w.distance(at) >= robot.radius + STANCE_SPARE)
}

/// Spare room of a stance beyond the footprint (m).
const STANCE_SPARE: f64 = 0.01;

/// The tables that stand where the robot would stand to manipulate
/// `obstacle` (believed `b`, at `pose`) as its policy does: each stance of
/// [`candidate_grasps`] that is clear of the walls and of the obstacle,
/// too close to exactly one other table, and reachable with that table
/// gone, as that table and the stance (a point). Moving the table off the
/// stance lets the blocker be grasped there.
pub fn stance_hemmed_by(
    scene: &Scene<'_>,
    obstacle: usize,
    b: &Belief,
    pose: &Pose,
    robot: &Robot,
    s: &Search,
) -> Vec<(usize, Rect)> {
    let mut out: Vec<(usize, Rect)> = Vec::new();
    let mut seen: Vec<Grasp> = Vec::new();
    for g in candidate_grasps(b, pose, robot, s) {
        if same_stance(&seen, &g) {
            continue;
        }
        seen.push(g);
        let at = (g.base.x, g.base.y);
        let near = |w: &Rect| w.distance(at) < robot.radius + STANCE_SPARE;
        if scene.walls.iter().any(near) {
            continue;
        }
        let hit: Vec<usize> = (0..scene.rects.len()).filter(|&k| near(&scene.rects[k])).collect();
        let [q] = hit[..] else {
            continue;
        };
        if q == obstacle {
            continue;
        }
        let without: Vec<Rect> = (0..scene.rects.len())
            .filter(|&j| j != q)
            .map(|j| scene.rects[j])
            .collect();
        if scene
            .roadmap
            .route(&scene.roadmap.free(&without), scene.robot_at, at)
            .is_some()
        {
            out.push((
                q,
                Rect {
                    x: at.0,
                    y: at.1,
                    theta: 0.0,
                    hx: 1e-3,
                    hy: 1e-3,
                },
            ));
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use std::f64::consts::{FRAC_PI_2, PI};

    use super::*;
    use crate::manip::fixtures::{exp1_pivot, on_office};
    use crate::manip::ramped;
    use crate::model::{Body, Joint};
    use crate::plan::{Manipulation, rollout};

    #[test]
    fn boundary_points_lie_on_the_face_the_angle_hits() {
        let half = (0.35, 0.7);
        let (p, n) = boundary(half, 0.0);
        assert_eq!((p, n), ((0.35, 0.0), (1.0, 0.0)));
        let (p, n) = boundary(half, FRAC_PI_2);
        assert!((p.0).abs() < 1e-9 && (p.1 - 0.7).abs() < 1e-9 && n == (0.0, 1.0));
        // Footnote 6 for a 1.4 x 0.7 table lying along x: 40.9 degrees
        // reaches the long face at 0.404 m from the centre.
        let a = (3.0_f64.sqrt() / 2.0).atan2(1.4 / 1.4);
        let (p, n) = boundary((0.7, 0.35), a);
        assert!((p.0 - 0.404).abs() < 1e-3 && n == (0.0, 1.0), "{p:?}");
    }

    #[test]
    fn a_grasp_puts_both_grippers_on_the_face_and_the_base_in_front() {
        let r = Robot::default();
        let g = grasp_at((0.45, 0.45), &Pose::new(1.0, 0.0, 0.0), PI, &r).unwrap();
        // The west face, the base west of it facing east.
        assert!((g.base.x - (1.0 - 0.45 - r.reach - r.standoff)).abs() < 1e-9);
        assert!(g.base.theta.abs() < 1e-9);
        // Left gripper (y > 0 for a robot facing east) at +spread.
        assert!((g.points[0].1 - r.spread).abs() < 1e-9 && (g.points[1].1 + r.spread).abs() < 1e-9);
        assert!(g.points.iter().all(|p| (p.0 + 0.45).abs() < 1e-9));
        // A face shorter than the grippers' spread is held with them
        // closer together, 3 cm from its corners; one under 26 cm cannot be
        // held.
        let g = grasp_at((0.45, 0.2), &Pose::default(), PI, &r).expect("a narrow face");
        assert!((g.points[0].1 - 0.17).abs() < 1e-9 && (g.points[1].1 + 0.17).abs() < 1e-9);
        assert!(grasp_at((0.45, 0.12), &Pose::default(), PI, &r).is_none());
    }

    /// Office 153 of the sweep: a desk whose locked wheel is at the corner
    /// by the doorway's jamb, held at the end away from it.
    fn desk_153() -> (Belief, Pose, Grasp, Robot) {
        let mut b = Belief::prior("desk1", (0.275, 0.525));
        b.mass = 35.0;
        b.joint = Joint {
            wx: 0.25,
            wy: -0.47,
            mu_x: 2.5,
            mu_y: 2.5,
            mu_theta: 0.1,
        };
        let pose = Pose::new(-0.42, 1.13, 0.0);
        let r = Robot::default();
        let g = grasp_at(b.half, &pose, 2.31, &r).expect("the west face");
        (b, pose, g, r)
    }

    #[test]
    fn a_door_stance_turned_past_fifty_degrees_closes_the_grippers_in_and_keeps_them_in_reach() {
        let (b, pose, g, r) = desk_153();
        let yaw = door_yaw(&g, (b.joint.wx, b.joint.wy), &r);
        // The stance that turns with the desk is turned the most the
        // grippers allow, 70 degrees off the face; they close in so both
        // stay in their workspace.
        assert!(yaw.abs() > 60f64.to_radians(), "{}", yaw.to_degrees());
        let yawed = grasp_yawed(b.half, &pose, 2.31, &r, yaw).expect("a yawed grasp");
        let spread = 0.5 * (yawed.points[0].0 - yawed.points[1].0).hypot(yawed.points[0].1 - yawed.points[1].1);
        assert!(spread < r.spread - 0.05, "{spread}");
        // Turned anticlockwise about the wheel at 0.3 m/s (the far
        // corner), the grippers stay in reach through more than 80 degrees
        // (a stance turned 50 degrees loses them before 50).
        let w = 0.3 / (2.0 * b.half.0 - 0.025).hypot(2.0 * b.half.1 - 0.055);
        let twist = [w * b.joint.wy, -w * b.joint.wx, w];
        let turn = |g: &Grasp| {
            let m = Manipulation {
                body: Body {
                    half: b.half,
                    mass: b.mass,
                },
                joint: b.joint,
                object: pose,
                base: g.base,
                grasp: g.points,
                plan: (0..250).map(|i| ramped(twist, (i + 1) as f64 * 0.04, 0.4)).collect(),
                dt: 0.04,
                max_force: r.max_force,
                config: r.config,
            };
            let ro = rollout(&m);
            let n = ro.workspace_until.unwrap_or(ro.object.len() - 1);
            (ro.object[n].theta - pose.theta).to_degrees()
        };
        let wide = turn(&yawed);
        assert!(wide > 80.0, "{wide}");
        let old = grasp_yawed(b.half, &pose, 2.31, &r, 50f64.to_radians()).expect("a grasp");
        assert!(turn(&old) < wide - 20.0, "{} {wide}", turn(&old));
    }

    #[test]
    fn a_stance_hemmed_in_from_behind_steps_in() {
        let map = crate::fixtures::office();
        let pose = Pose::new(-0.45, -0.6, 0.0);
        let half = (0.35, 0.7);
        let r = Robot {
            radius: map.radius,
            ..Robot::default()
        };
        let g = grasp_at(half, &pose, PI, &r).expect("the west face");
        // Nothing behind: the rest stance.
        let same = on_office(&map, |scene| stepped_in(scene, half, &pose, &r, g)).expect("a clear stance");
        assert_eq!(same.nearer, 0.0);
        // A cabinet 0.3 m behind the rest stance's centre: the base steps
        // 10 cm in, clear of it, the grippers on the same face.
        let mut hemmed = map.clone();
        hemmed.obstacles.push((
            "cabinet".into(),
            Rect {
                x: g.base.x - 0.3 - 0.2,
                y: -0.6,
                theta: 0.0,
                hx: 0.2,
                hy: 0.6,
            },
        ));
        let stepped = on_office(&hemmed, |scene| {
            assert!(!stance_clear(scene, (g.base.x, g.base.y), &r));
            let s = stepped_in(scene, half, &pose, &r, g).expect("a stance stepped in");
            assert!(stance_clear(scene, (s.base.x, s.base.y), &r));
            s
        });
        assert_eq!(stepped.nearer, NEARER);
        assert!((stepped.base.x - g.base.x - NEARER).abs() < 1e-9 && stepped.points == g.points);
        // The grippers, 10 cm nearer the body, are still in the workspace.
        let ws = r.config.workspace;
        let ahead = pose.x + g.points[0].0 - stepped.base.x;
        assert!(ahead > ws.x.0 && ahead < ws.x.1, "{ahead}");
    }

    #[test]
    fn a_table_standing_where_the_robot_would_stand_to_turn_a_pivot_is_found() {
        let mut map = crate::fixtures::office();
        let mut b = Belief::prior("rectangular", (0.35, 0.7));
        b.joint = exp1_pivot();
        let pose = Pose::new(-0.45, -0.6, 0.0);
        let robot = Robot {
            radius: map.radius,
            ..Robot::default()
        };
        let s = Search::default();
        let found = |map: &crate::regions::Map| {
            on_office(map, |scene| {
                let free = scene.roadmap.free(scene.rects);
                let clear: Vec<(f64, f64)> = candidate_grasps(&b, &pose, &robot, &s)
                    .iter()
                    .map(|g| (g.base.x, g.base.y))
                    .filter(|&at| {
                        stance_clear(scene, at, &robot) && scene.roadmap.route(&free, scene.robot_at, at).is_some()
                    })
                    .collect();
                (stance_hemmed_by(scene, 1, &b, &pose, &robot, &s), clear)
            })
        };
        let (none, clear) = found(&map);
        assert!(none.iter().all(|(k, _)| *k != 2), "{none:?}");
        let at = *clear
            .first()
            .expect("Exp. 1 has a clear, reachable stance to turn the long table");
        // A stool beside that stance: found, with the stance, and the
        // stance is no longer one the search may use.
        map.obstacles.push((
            "stool".into(),
            Rect {
                x: at.0 - 0.3,
                y: at.1,
                theta: 0.0,
                hx: 0.2,
                hy: 0.2,
            },
        ));
        let (hemmed, clear) = found(&map);
        assert!(!clear.contains(&at));
        let stance = hemmed
            .iter()
            .find(|(k, _)| *k == 2)
            .map(|(_, r)| (r.x, r.y))
            .expect("the stool hems the stance in");
        assert!((stance.0 - at.0).hypot(stance.1 - at.1) < 1e-9, "{stance:?} vs {at:?}");
    }
}
