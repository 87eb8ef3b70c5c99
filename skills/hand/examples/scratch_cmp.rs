use hand::params::{HandParams, ObjectParams};
use hand::reduced::ReducedHand;
use hand::world::HandWorld;
fn main() {
    { let w0 = hand::task::pinched_world(&HandParams::default(), &ObjectParams::default(), -0.015, [3.0,3.0]); let mut w = w0.clone(); let t=std::time::Instant::now(); for _ in 0..2000 { w.step(); } println!("full step {:.1} us", t.elapsed().as_secs_f64()*1e6/2000.0); let mut r = ReducedHand::from_world(&w0); let t=std::time::Instant::now(); for _ in 0..20000 { r.step(); } println!("reduced step {:.2} us", t.elapsed().as_secs_f64()*1e6/20000.0); }
    let p = HandParams::default();
    let o = ObjectParams::default();
    for pull in [1.0, 2.0, 3.0] {
    let mut w = HandWorld::new(&p, &o, [[0.0;3];2], [0.0, -0.5]);
    let mut r = ReducedHand::from_world(&w);
    w.set_pull([pull, 0.0]); r.set_pull([pull, 0.0]);
    for t in 0..300 { w.step(); r.step(); if t%100==99 { let a=w.state(); let b=r.state(); println!("pull {pull} t{t} full q {:?}\n           red  q {:?}", a.q.map(|f|f.map(|x|(x*1000.0).round()/1000.0)), b.q.map(|f|f.map(|x|(x*1000.0).round()/1000.0))); } }
    }
}
#[allow(dead_code)]
fn unused() {}
