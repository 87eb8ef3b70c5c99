//! Scratch: the NAMO planner on a shipped scenario with prior beliefs.
use namo::manip::Belief;
use namo::planner::{Config, plan};
use namo::regions::Map;
use sim::Sim;
use sim::scenario::{SHIPPED, parse};

fn main() {
    let name = std::env::args().nth(1).unwrap_or("namo-exp1".into());
    let text = SHIPPED.iter().find(|(n, _)| *n == name).unwrap().1;
    let sc = parse(&name, text).unwrap();
    let s = Sim::new(sc.spec.clone());
    let map = Map::from_interface(&s.map(), &s.objects(), 0.33);
    let beliefs: Vec<Belief> = map.obstacles.iter().map(|(n, r)| Belief::prior(n, (r.hx, r.hy))).collect();
    let st = s.state();
    let t = std::time::Instant::now();
    let d = plan(&map, &beliefs, (st.pose.x, st.pose.y), sc.goal, &Config::default(), None, &[]).unwrap();
    println!("{:?}", t.elapsed());
    println!("regions {:?} robot {:?} goal {:?}", d.regions.iter().map(|r| (r.centroid, r.nodes)).collect::<Vec<_>>(), d.robot_region, d.goal_region);
    for a in &d.actions { println!("{a:?}"); }
    if let Some(p) = &d.chosen {
        println!("chosen {} {} twist {:?} grasp {:?} dur {} opens {} maxf {:.1} reward {:.2} q {:.2} succ {}", p.object, p.kind.name(), p.twist, p.grasp, p.duration, p.opens_at, p.max_force, p.reward, p.q, p.success);
    }
    for c in &d.cache { if let Some(p) = &c.plan { println!("cache {} {} q {:.2} reward {:.2} opens {:.2} rollouts {} totals {:?} maxf {:.1}", p.object, p.kind.name(), p.q, p.reward, p.opens_at, p.rollouts, p.totals, p.max_force); } }
}
