use nalgebra::DMatrix;
use pilco::cascade::{dynamics_tensors, predict, value_and_gradient};
use pilco::{Gp, Policy, Training, cartpole};
use std::time::Instant;
fn main() {
    let task = cartpole::task();
    let mut inputs = Vec::new();
    let mut targets = Vec::new();
    let mut s = [0.0, 0.0, 0.0, 0.1];
    for k in 0..(std::env::args().nth(1).map(|a| a.parse().unwrap()).unwrap_or(40usize)) {
        let u = 8.0 * ((k as f64) * 0.7).sin();
        let n = cartpole::advance(&s, u);
        inputs.push(task.gp_input(&s, &[u]));
        targets.push((0..4).map(|i| n[i] - s[i]).collect::<Vec<_>>());
        s = n;
    }
    let x = DMatrix::from_fn(inputs.len(), 6, |i, j| inputs[i][j]);
    let y = DMatrix::from_fn(inputs.len(), 4, |i, j| targets[i][j]);
    let t = Instant::now();
    let gp = Gp::train(x, y, None, &Training::default()).unwrap();
    println!("gp train {:?}", t.elapsed());
    let d = dynamics_tensors(&gp).unwrap();
    let policy = Policy::rbf(
        50,
        vec![10.0],
        &[0.0, 0.0, 0.0, 0.0, -1.0],
        &[0.1; 5],
        &[1.0, 1.0, 1.0, 0.7, 0.7],
        1,
    );
    let t = Instant::now();
    let p = predict(&task, &d, &policy, &policy.theta().unwrap()).unwrap();
    println!("predict {:?} J {}", t.elapsed(), p.total);
    let reps: usize = std::env::args().nth(2).map(|a| a.parse().unwrap()).unwrap_or(1);
    for _ in 1..reps {
        value_and_gradient(&task, &d, &policy, &policy.params).unwrap();
    }
    let t = Instant::now();
    let (j, g) = value_and_gradient(&task, &d, &policy, &policy.params).unwrap();
    println!(
        "value+grad {:?} J {j} |g| {}",
        t.elapsed(),
        g.iter().map(|v| v * v).sum::<f64>().sqrt()
    );
}
