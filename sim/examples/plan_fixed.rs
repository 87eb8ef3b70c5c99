//! Scratch: replanning the long table as a fixed point.
use namo::control::Pose;
use namo::manip::{Belief, Robot, grasp_at};
use namo::model::Joint;
use namo::planner::{Config, plan};
use namo::regions::{Map, Roadmap, Settings};
use sim::Sim;
use sim::scenario::{SHIPPED, parse};

fn main() {
    let text = SHIPPED.iter().find(|(n, _)| *n == "namo-exp1").unwrap().1;
    let sc = parse("x", text).unwrap();
    let s = Sim::new(sc.spec.clone());
    let map = Map::from_interface(&s.map(), &s.objects(), 0.33);
    let mut beliefs: Vec<Belief> = map.obstacles.iter().map(|(n, r)| Belief::prior(n, (r.hx, r.hy))).collect();
    beliefs[1].joint = Joint { wx: -0.315, wy: 0.63, mu_x: 0.5, mu_y: 2.8, mu_theta: 0.27 };
    beliefs[1].updates = 1;
    let robot = (-1.52, -0.6);
    let r = &map.obstacles[1].1;
    let pose = Pose::new(r.x, r.y, r.theta);
    let (angles, twists) = namo::manip::policy(&beliefs[1], &[0.3]);
    println!("angles {angles:?} twists {twists:?}");
    let rm = Roadmap::build(&map, &Settings::default());
    let free = rm.free(&map.rects());
    for a in angles {
        let g = grasp_at((r.hx, r.hy), &pose, a, &Robot::default()).unwrap();
        let at = (g.base.x, g.base.y);
        let clear: Vec<f64> = map.walls.iter().chain(&map.rects()).map(|w| w.distance(at)).collect();
        println!("grasp {g:?} clear {clear:?} route {:?}", rm.route(&free, robot, at));
    }
    let g0 = grasp_at((r.hx, r.hy), &pose, -2.284520705739662, &Robot::default()).unwrap();
    let yaw = namo::manip::door_yaw(&g0, (-0.315, 0.63), &Robot::default());
    println!("yaw {}", yaw.to_degrees());
    let g = namo::manip::grasp_yawed((r.hx, r.hy), &pose, -2.284520705739662, &Robot::default(), yaw).unwrap();
    for (g2, g3) in [(2.0, 0.5), (3.0, 2.0), (4.0, 5.0), (6.0, 20.0)] {
    for t in &twists[1..] {
        let m = namo::plan::Manipulation {
            body: namo::model::Body { half: (r.hx, r.hy), mass: 35.0 },
            joint: beliefs[1].joint,
            object: pose,
            base: g.base,
            grasp: g.points,
            plan: (0..225).map(|i| namo::manip::ramped(*t, (i + 1) as f64 * 0.04, 0.4)).collect(),
            dt: 0.04,
            max_force: 150.0,
            config: namo::control::Config { gains: (4.0, g2, g3), ..namo::control::Config::default() },
        };
        let ro = namo::plan::rollout(&m);
        println!("gains {g2} {g3} twist {t:?} ws_until {:?} maxf {:.1}", ro.workspace_until, ro.max_wrist);
        for k in (0..ro.object.len().min(90)).step_by(10) {
            let o = ro.object[k]; let b = ro.base[k];
            let orect = namo::regions::Rect { x: o.x, y: o.y, theta: o.theta, hx: r.hx, hy: r.hy };
            let mut rects = map.rects(); rects[1] = orect;
            let fr = rm.free(&rects);
            let wall_d: f64 = map.walls.iter().chain(std::iter::once(&map.rects()[0])).map(|w| w.distance((b.x, b.y))).fold(9.0, f64::min);
            let gp = ro.grippers[k];
            println!("  grippers ({:.2},{:.2}) ({:.2},{:.2})", gp[0].x, gp[0].y, gp[1].x, gp[1].y);
            println!("  t {:.1} obj ({:.2},{:.2},{:.2}) base ({:.2},{:.2},{:.2}) base-clear {:.2} open {}", k as f64 * 0.04, o.x, o.y, o.theta, b.x, b.y, b.theta, wall_d, rm.connected(&fr, (b.x, b.y), sc.goal));
        }
    }
    }
    let d = plan(&map, &beliefs, robot, sc.goal, &Config::default(), Some("rectangular"), &[]).unwrap();
    println!("{:?}", d.actions);
    if let Some(p) = d.chosen { println!("{} {:?} twist {:?} opens {} q {} reward {} totals {:?} success {}", p.kind.name(), p.grasp, p.twist, p.opens_at, p.q, p.reward, p.totals, p.success); }
}

#[allow(dead_code)]
fn unused() {}
