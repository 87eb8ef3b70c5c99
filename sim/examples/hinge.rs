use sim::Sim;
use sim::scenario::{SHIPPED, parse};
fn main() {
    let text = SHIPPED.iter().find(|(n, _)| *n == "namo-exp1").unwrap().1;
    for f in [20.0, 30.0, 45.0, 60.0, 90.0] {
        let mut s = Sim::new(parse("x", text).unwrap().spec);
        for _ in 0..50 {
            s.apply_force("rectangular", -0.35, 0.3, -f / 2.0, 0.0).unwrap();
            s.apply_force("rectangular", -0.35, -0.3, -f / 2.0, 0.0).unwrap();
            s.step();
        }
        let o = s.objects().objects.into_iter().find(|o| o.name == "rectangular").unwrap();
        println!("{f} N for 1 s: {:.3} {:.3} {:.4}", o.pose.x, o.pose.y, o.pose.theta);
    }
}
