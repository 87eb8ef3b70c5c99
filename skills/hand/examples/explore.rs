use hand::params::*;
use hand::world::*;
fn main() {
    let mut p = HandParams::default();
    let args: Vec<f64> = std::env::args().skip(1).map(|a| a.parse().unwrap()).collect();
    let (y0, tr, tl, r, mu, x0) = (args[0], args[1], args[2], args[3], args[4], args[5]);
    p.pad_friction = mu;
    let o = ObjectParams { radius: r, friction: mu, ..Default::default() };
    let mut w = HandWorld::new(&p, &o, [[0.0; 3]; 2], [x0, y0]);
    w.hold_object(true);
    w.set_pull([tr, tl]);
    for _ in 0..50 { w.step(); }
    w.hold_object(false);
    let mut out = String::new();
    for k in 0..300 {
        w.step();
        if k == 49 || k == 299 {
            let s = w.state();
            let c = w.contacts();
            out += &format!(" | t={:.1} ({:.3},{:.3}) c={} F=[{:.2},{:.2}] qr={:?} ql={:?}", w.time(), s.object[0], s.object[1],
              c.links.iter().flatten().map(|&b| if b {'1'} else {'0'}).collect::<String>(), c.tip_force[0], c.tip_force[1],
              s.q[0].map(|x| (x*100.0).round()/100.0), s.q[1].map(|x| (x*100.0).round()/100.0));
        }
    }
    if let (Some(a), Some(b)) = (args.get(6), args.get(7)) {
        w.set_pull([*a, *b]);
        for k in 0..300 {
            w.step();
            if k % 60 == 59 {
                let s = w.state();
                let c = w.contacts();
                out += &format!(" | ({:.3},{:.3}) c={}", s.object[0], s.object[1], c.links.iter().flatten().map(|&b| if b {'1'} else {'0'}).collect::<String>());
            }
        }
    }
    println!("{out}");
}
