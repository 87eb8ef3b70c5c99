//! PILCO's pieces against independent references: Monte Carlo through the same GP,
//! finite differences, and a known function.

use nalgebra::{DMatrix, DVector};
use pilco::Squash;
use pilco::cascade::{Task, dynamics_tensors, value_and_gradient};
use pilco::cost::{Cost, Saturating};
use pilco::gp::{Gp, Hyper, Training, nlml};
use pilco::moments::{Gaussian, augment_trig, gp_moments};
use pilco::{Policy, cartpole};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal, StandardNormal};

fn gauss(rng: &mut ChaCha8Rng) -> f64 {
    Distribution::<f64>::sample(&StandardNormal, rng)
}

/// Samples of N(m, S) through S's Cholesky factor.
fn samples(m: &[f64], s: &[f64], n: usize, seed: u64) -> Vec<Vec<f64>> {
    let d = m.len();
    let l = DMatrix::from_row_slice(d, d, s).cholesky().expect("SPD").l();
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    (0..n)
        .map(|_| {
            let z = DVector::from_fn(d, |_, _| gauss(&mut rng));
            let x = &l * z;
            (0..d).map(|i| m[i] + x[i]).collect()
        })
        .collect()
}

/// Checks `grad` against central differences of `f` at `p` in the coordinates
/// `coords`: within `abs + rel |numeric|`.
fn assert_gradient(
    what: &str,
    f: impl Fn(&[f64]) -> f64,
    p: &[f64],
    grad: &[f64],
    coords: &[usize],
    eps: f64,
    tol: (f64, f64),
) {
    for &i in coords {
        let (mut a, mut b) = (p.to_vec(), p.to_vec());
        a[i] += eps;
        b[i] -= eps;
        let fd = (f(&a) - f(&b)) / (2.0 * eps);
        assert!(
            (fd - grad[i]).abs() < tol.0 + tol.1 * fd.abs(),
            "{what}[{i}]: analytic {} numeric {fd}",
            grad[i]
        );
    }
}

/// A two-output GP trained on a smooth function of three inputs.
fn trained_gp(n: usize, seed: u64) -> Gp {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let noise = Normal::new(0.0, 0.02).expect("valid");
    let x = DMatrix::from_fn(n, 3, |_, _| 1.5 * gauss(&mut rng));
    let y = DMatrix::from_fn(n, 2, |i, j| {
        let (a, b, c) = (x[(i, 0)], x[(i, 1)], x[(i, 2)]);
        let f = if j == 0 {
            a.sin() + 0.3 * b
        } else {
            (0.5 * b).cos() * c.tanh()
        };
        f + noise.sample(&mut rng)
    });
    Gp::train(
        x,
        y,
        None,
        &Training {
            restarts: 1,
            max_full: 10_000,
            ..Training::default()
        },
    )
    .expect("trains")
}

#[test]
fn gp_recovers_a_known_function_and_its_relevant_inputs() {
    // y = sin(2 x1) + noise; x2 is irrelevant.
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let noise = Normal::new(0.0, 0.05).expect("valid");
    let n = 120;
    let x = DMatrix::from_fn(n, 2, |_, _| 2.0 * gauss(&mut rng));
    let y = DMatrix::from_fn(n, 1, |i, _| (2.0 * x[(i, 0)]).sin() + noise.sample(&mut rng));
    let gp = Gp::train(x, y, None, &Training::default()).expect("trains");
    let h = &gp.hyp[0];
    let (l1, l2) = (h.log_ell[0].exp(), h.log_ell[1].exp());
    assert!((0.2..2.0).contains(&l1), "relevant length-scale {l1}");
    assert!(
        l2 > 5.0 * l1,
        "the irrelevant input's length-scale {l2} should be much longer than {l1}"
    );
    let sn = h.log_sn.exp();
    assert!((0.025..0.1).contains(&sn), "noise {sn} (true 0.05)");
    for &t in &[-1.5, -0.4, 0.3, 1.2] {
        let (m, v) = gp.predict(&[t, 0.7]);
        assert!(
            (m[0] - (2.0 * t).sin()).abs() < 0.08,
            "f({t}) = {} predicted {}",
            (2.0 * t).sin(),
            m[0]
        );
        assert!(v[0] > 0.0 && v[0] < 0.01, "variance {}", v[0]);
    }
    // Far from the data the prediction returns to the prior.
    let (m, v) = gp.predict(&[40.0, 0.0]);
    assert!(m[0].abs() < 1e-6 && (v[0] - h.sf2()).abs() < 1e-6);
}

#[test]
fn the_marginal_likelihood_gradient_matches_finite_differences() {
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let x = DMatrix::from_fn(30, 3, |_, _| gauss(&mut rng));
    let y = DVector::from_fn(30, |i, _| x[(i, 0)].sin() + 0.1 * gauss(&mut rng));
    let h = Hyper {
        log_ell: vec![0.1, -0.3, 0.4],
        log_sf: 0.2,
        log_sn: -1.5,
    };
    let (_, g) = nlml(&x, &y, &h).expect("PD");
    let flat = |h: &Hyper| {
        let mut v = h.log_ell.clone();
        v.extend([h.log_sf, h.log_sn]);
        v
    };
    let unflat = |v: &[f64]| Hyper {
        log_ell: v[..3].to_vec(),
        log_sf: v[3],
        log_sn: v[4],
    };
    let p = flat(&h);
    let value = |v: &[f64]| nlml(&x, &y, &unflat(v)).expect("PD").0;
    assert_gradient(
        "d nlml",
        value,
        &p,
        &g,
        &(0..p.len()).collect::<Vec<_>>(),
        1e-5,
        (1e-5, 1e-5),
    );
}

/// Moment matching against 10^5 samples through the same GP, for three input covariances.
#[test]
fn moment_matching_matches_monte_carlo() {
    let gp = trained_gp(60, 11);
    let dyn_t = dynamics_tensors(&gp).expect("tensors");
    let m = [0.3, -0.2, 0.5];
    let covs: [[f64; 9]; 3] = [
        [0.01, 0.0, 0.0, 0.0, 0.01, 0.0, 0.0, 0.0, 0.01],
        [0.3, 0.1, 0.0, 0.1, 0.2, -0.05, 0.0, -0.05, 0.25],
        [1.0, 0.3, 0.2, 0.3, 0.8, 0.1, 0.2, 0.1, 0.6],
    ];
    for (k, s) in covs.iter().enumerate() {
        let p = gp_moments(&dyn_t, &Gaussian::new(&m, s).expect("gaussian")).expect("moments");
        let mean = p.mean.to_vec1::<f64>().expect("mean");
        let cov = p.cov.flatten_all().expect("flat").to_vec1::<f64>().expect("cov");
        // cov(x, y) = S V.
        let c = Gaussian::new(&m, s)
            .expect("g")
            .cov
            .matmul(&p.v)
            .expect("C")
            .flatten_all()
            .expect("f")
            .to_vec1::<f64>()
            .expect("C");
        let n = 100_000;
        let xs = samples(&m, s, n, 100 + k as u64);
        let mut mu = [0.0; 2];
        let mut second = [0.0; 4];
        let mut var = [0.0; 2];
        let mut cross = [0.0; 6];
        for x in &xs {
            let (f, v) = gp.predict(x);
            for a in 0..2 {
                mu[a] += f[a];
                var[a] += v[a];
                for b in 0..2 {
                    second[a * 2 + b] += f[a] * f[b];
                }
                for i in 0..3 {
                    cross[i * 2 + a] += (x[i] - m[i]) * f[a];
                }
            }
        }
        let nf = n as f64;
        for v in &mut mu {
            *v /= nf;
        }
        for a in 0..2 {
            let sd = (second[a * 2 + a] / nf - mu[a] * mu[a] + var[a] / nf).sqrt();
            let tol = 4.0 * sd / nf.sqrt() + 1e-4;
            assert!(
                (mean[a] - mu[a]).abs() < tol,
                "cov {k}: mean[{a}] {} vs MC {} (tol {tol})",
                mean[a],
                mu[a]
            );
            for b in 0..2 {
                let mc = second[a * 2 + b] / nf - mu[a] * mu[b] + if a == b { var[a] / nf } else { 0.0 };
                let tol = 0.02 * sd * sd + 2e-4;
                assert!(
                    (cov[a * 2 + b] - mc).abs() < tol,
                    "cov {k}: S[{a}{b}] {} vs MC {mc} (tol {tol})",
                    cov[a * 2 + b]
                );
            }
            for i in 0..3 {
                let mc = cross[i * 2 + a] / nf;
                let tol = 0.02 * sd * s[i * 4].sqrt() + 2e-4;
                assert!(
                    (c[i * 2 + a] - mc).abs() < tol,
                    "cov {k}: C[{i}{a}] {} vs MC {mc}",
                    c[i * 2 + a]
                );
            }
        }
    }
}

#[test]
fn squashing_and_trig_features_match_monte_carlo() {
    let m = [0.4, -1.1];
    let s = [0.5, 0.2, 0.2, 0.3];
    let g = Gaussian::new(&m, &s).expect("g");
    let e = [2.0, 0.5];
    let bound = pilco::linalg::vector(&e).expect("b");
    let n = 100_000;
    let xs = samples(&m, &s, n, 7);
    let nf = n as f64;
    for squash in [Squash::Sin, Squash::Sat] {
        let (mean, cov, gain) = squash.moments(&g, &bound).expect("squash");
        let mean = mean.to_vec1::<f64>().expect("m");
        let cov = cov.flatten_all().expect("f").to_vec1::<f64>().expect("c");
        let gain = gain.to_vec1::<f64>().expect("g");
        let f = |x: &Vec<f64>| [squash.apply(x[0], e[0]), squash.apply(x[1], e[1])];
        let mu: Vec<f64> = (0..2).map(|a| xs.iter().map(|x| f(x)[a]).sum::<f64>() / nf).collect();
        for a in 0..2 {
            assert!((mean[a] - mu[a]).abs() < 0.01, "{squash:?} mean {a}");
            for b in 0..2 {
                let mc = xs.iter().map(|x| (f(x)[a] - mu[a]) * (f(x)[b] - mu[b])).sum::<f64>() / nf;
                assert!(
                    (cov[a * 2 + b] - mc).abs() < 0.01,
                    "{squash:?} cov {a}{b}: {} vs {mc}",
                    cov[a * 2 + b]
                );
            }
            // cov(x, squashed) = S diag(gain)
            for i in 0..2 {
                let mc = xs.iter().map(|x| (x[i] - m[i]) * (f(x)[a] - mu[a])).sum::<f64>() / nf;
                assert!((s[i * 2 + a] * gain[a] - mc).abs() < 0.01, "{squash:?} cross {i}{a}");
            }
        }
    }
    let trig = augment_trig(&g, 1).expect("trig");
    let tm = trig.mean.to_vec1::<f64>().expect("m");
    let tc = trig.cov.flatten_all().expect("f").to_vec1::<f64>().expect("c");
    // [x0, x1, sin x1, cos x1]
    let z = |x: &Vec<f64>| [x[0], x[1], x[1].sin(), x[1].cos()];
    let zm: Vec<f64> = (0..4).map(|a| xs.iter().map(|x| z(x)[a]).sum::<f64>() / nf).collect();
    for a in 0..4 {
        assert!((tm[a] - zm[a]).abs() < 0.01, "trig mean {a}: {} vs {}", tm[a], zm[a]);
        for b in 0..4 {
            let mc = xs.iter().map(|x| (z(x)[a] - zm[a]) * (z(x)[b] - zm[b])).sum::<f64>() / nf;
            assert!(
                (tc[a * 4 + b] - mc).abs() < 0.01,
                "trig cov {a}{b}: {} vs {mc}",
                tc[a * 4 + b]
            );
        }
    }
}

#[test]
fn expected_cost_and_its_variance_match_sampling() {
    let cost = Saturating {
        dims: vec![0, 2],
        target: vec![0.5, -0.2],
        w: vec![1.0, 0.3, 0.3, 2.0],
        width: 0.6,
        weight: 1.0,
    };
    let m = [0.1, 7.0, 0.3];
    let s = [0.2, 0.0, 0.05, 0.0, 1.0, 0.0, 0.05, 0.0, 0.1];
    let (e, v) = cost.expected(&Gaussian::new(&m, &s).expect("g")).expect("cost");
    let (e, v) = (e.to_scalar::<f64>().expect("e"), v.to_scalar::<f64>().expect("v"));
    let n = 100_000;
    let cs: Vec<f64> = samples(&m, &s, n, 9).iter().map(|x| cost.value(x)).collect();
    let mc = cs.iter().sum::<f64>() / n as f64;
    let mv = cs.iter().map(|c| (c - mc).powi(2)).sum::<f64>() / n as f64;
    assert!(
        (e - mc).abs() < 4.0 * (mv / n as f64).sqrt() + 1e-4,
        "E[c] {e} vs MC {mc}"
    );
    assert!((v - mv).abs() < 0.02 * mv + 1e-4, "var[c] {v} vs MC {mv}");
}

#[test]
fn bad_cost_shapes_are_reported() {
    let bad = Saturating {
        dims: vec![0, 1],
        target: vec![0.0, 0.0],
        w: vec![1.0, 0.0, 0.0],
        width: 0.5,
        weight: 1.0,
    };
    assert!(bad.check(4).unwrap_err().contains("2x2"));
    let outside = Saturating {
        dims: vec![7],
        target: vec![0.0],
        w: vec![1.0],
        width: 0.5,
        weight: 1.0,
    };
    assert!(outside.check(4).unwrap_err().contains("outside"));
}

/// A small cart-pole model from random transitions.
fn cartpole_model() -> (Task, Gp) {
    let mut task = cartpole::task();
    task.horizon = 6;
    // Near the top, where the cost (and so the gradient) is informative.
    task.start_mean[3] = 2.8;
    let mut rng = ChaCha8Rng::seed_from_u64(2);
    let mut inputs = Vec::new();
    let mut targets = Vec::new();
    for _ in 0..40 {
        let s = [
            0.3 * gauss(&mut rng),
            0.5 * gauss(&mut rng),
            1.0 * gauss(&mut rng),
            3.0 * gauss(&mut rng),
        ];
        let u = 6.0 * gauss(&mut rng);
        let next = cartpole::advance(&s, u);
        inputs.push(task.gp_input(&s, &[u]));
        targets.push((0..4).map(|i| next[i] - s[i]).collect::<Vec<_>>());
    }
    let x = DMatrix::from_fn(inputs.len(), 6, |i, j| inputs[i][j]);
    let y = DMatrix::from_fn(inputs.len(), 4, |i, j| targets[i][j]);
    let gp = Gp::train(
        x,
        y,
        None,
        &Training {
            restarts: 0,
            iterations: 40,
            ..Training::default()
        },
    )
    .expect("trains");
    (task, gp)
}

fn check_gradient(task: &Task, gp: &Gp, policy: &Policy) {
    let dyn_t = dynamics_tensors(gp).expect("tensors");
    let (j, g) = value_and_gradient(task, &dyn_t, policy, &policy.params).expect("J");
    assert!(j.is_finite() && j > 0.0);
    // Central differences with a step large enough that round-off in J (whose
    // moments cancel large GP weights) stays below the truncation error.
    let coords: Vec<usize> = (0..policy.params.len())
        .step_by((policy.params.len() / 12).max(1))
        .collect();
    assert!(coords.len() >= 5);
    let value = |p: &[f64]| value_and_gradient(task, &dyn_t, policy, p).expect("J").0;
    assert_gradient("dJ/dθ", value, &policy.params, &g, &coords, 1e-4, (1e-6, 1e-4));
    assert!(
        g.iter().any(|v| v.abs() > 1e-4),
        "a gradient that is all zero proves nothing"
    );
}

#[test]
fn the_long_term_cost_gradient_matches_finite_differences_for_both_policies() {
    let (task, gp) = cartpole_model();
    let linear = Policy::linear(5, vec![cartpole::MAX_FORCE], 4);
    check_gradient(&task, &gp, &linear);
    let rbf = Policy::rbf(
        6,
        vec![cartpole::MAX_FORCE],
        &[0.0, 0.0, 0.0, 0.0, -1.0],
        &[0.3; 5],
        &[1.0, 1.0, 1.0, 0.7, 0.7],
        4,
    );
    check_gradient(&task, &gp, &rbf);
    // PILCO's saturation instead of the sine.
    check_gradient(&task, &gp, &rbf.with_squash(Squash::Sat));
}

#[test]
fn fitc_predicts_like_the_full_gp_on_smooth_data() {
    let full = trained_gp(300, 21);
    let sparse = Gp::train(
        full.x.clone(),
        full.y.clone(),
        Some(&full.hyp),
        &Training {
            restarts: 0,
            iterations: 0,
            max_full: 100,
            pseudo_inputs: 80,
            ..Training::default()
        },
    )
    .expect("trains");
    assert_eq!(sparse.posterior.centers.nrows(), 80);
    let mut rng = ChaCha8Rng::seed_from_u64(4);
    for _ in 0..20 {
        let x: Vec<f64> = (0..3).map(|_| gauss(&mut rng)).collect();
        let (a, _) = full.predict(&x);
        let (b, _) = sparse.predict(&x);
        for k in 0..2 {
            assert!((a[k] - b[k]).abs() < 0.05, "FITC {} vs full {} at {x:?}", b[k], a[k]);
        }
    }
}

#[test]
fn cost_values_are_the_tip_distance_for_cartpole() {
    let task = cartpole::task();
    let cost: &Cost = &task.cost;
    for s in [
        [0.0, 0.0, 0.0, std::f64::consts::PI],
        [0.2, 0.0, 0.0, 2.5],
        [0.0, 0.0, 0.0, 0.0],
    ] {
        let d = cartpole::tip_distance(&s);
        let want = 1.0 - (-d * d / (2.0 * 0.25 * 0.25)).exp();
        assert!((cost.value(&task.augment(&s)) - want).abs() < 1e-12);
    }
}

/// The gradients of moment matching's outputs with respect to its input mean and
/// covariance, against central differences.
#[test]
fn moment_matching_gradients_match_finite_differences() {
    use candle_core::{Tensor, Var};
    let gp = trained_gp(40, 17);
    let g = dynamics_tensors(&gp).expect("tensors");
    let m0 = vec![0.2, 0.9, -0.3];
    let s0 = vec![0.5, 0.2, 0.1, 0.2, 0.3, 0.05, 0.1, 0.05, 0.4];
    let weights: Vec<f64> = (0..12).map(|i| ((i as f64) * 0.77).sin() + 0.3).collect();
    // A fixed weighted sum of every output: mean (2), covariance (4), V (6).
    let fold = |m: &Tensor, s: &Tensor| -> candle_core::Result<Tensor> {
        let p = gp_moments(
            &g,
            &Gaussian {
                mean: m.clone(),
                cov: s.clone(),
            },
        )?;
        let flat = Tensor::cat(&[&p.mean, &p.cov.flatten_all()?, &p.v.flatten_all()?], 0)?;
        (flat * pilco::linalg::vector(&weights)?)?.sum(0)
    };
    let value = |m: &[f64], s: &[f64]| {
        fold(
            &pilco::linalg::vector(m).expect("m"),
            &Tensor::from_slice(s, (3, 3), &candle_core::Device::Cpu).expect("s"),
        )
        .expect("fold")
        .to_scalar::<f64>()
        .expect("scalar")
    };
    let mv = Var::from_tensor(&pilco::linalg::vector(&m0).expect("m")).expect("var");
    let sv = Var::from_tensor(&Tensor::from_slice(&s0, (3, 3), &candle_core::Device::Cpu).expect("s")).expect("var");
    let grads = fold(mv.as_tensor(), sv.as_tensor())
        .expect("fold")
        .backward()
        .expect("backward");
    let gm = grads.get(mv.as_tensor()).expect("dm").to_vec1::<f64>().expect("dm");
    let gs = grads
        .get(sv.as_tensor())
        .expect("dS")
        .flatten_all()
        .expect("f")
        .to_vec1::<f64>()
        .expect("dS");
    assert_gradient("d/dm", |m| value(m, &s0), &m0, &gm, &[0, 1, 2], 1e-4, (1e-4, 1e-4));
    assert_gradient(
        "d/dS",
        |s| value(&m0, s),
        &s0,
        &gs,
        &(0..9).collect::<Vec<_>>(),
        1e-4,
        (1e-4, 1e-4),
    );
}

/// The fused second-moment operation (the model's constant weights) gives the same
/// values and gradients as the same formulas as plain candle operations.
#[test]
fn the_fused_second_moments_equal_the_plain_graph() {
    use candle_core::{Tensor, Var};
    let gp = trained_gp(40, 23);
    let fused = dynamics_tensors(&gp).expect("tensors");
    assert!(fused.weights.is_some());
    let mut plain = fused.clone();
    plain.weights = None;
    let s0 = [0.5, 0.2, 0.1, 0.2, 0.3, 0.05, 0.1, 0.05, 0.4];
    let run = |g: &pilco::moments::GpTensors| {
        let mv = Var::from_tensor(&pilco::linalg::vector(&[0.2, 0.9, -0.3]).expect("m")).expect("var");
        let sv =
            Var::from_tensor(&Tensor::from_slice(&s0, (3, 3), &candle_core::Device::Cpu).expect("s")).expect("var");
        let p = gp_moments(
            g,
            &Gaussian {
                mean: mv.as_tensor().clone(),
                cov: sv.as_tensor().clone(),
            },
        )
        .expect("moments");
        let cov = p.cov.flatten_all().expect("f").to_vec1::<f64>().expect("cov");
        let f = (p.cov.flatten_all().expect("f") * pilco::linalg::vector(&[1.0, 0.3, 0.3, 2.0]).expect("w"))
            .expect("mul")
            .sum(0)
            .expect("sum");
        let grads = f.backward().expect("backward");
        let mut g = grads
            .get(sv.as_tensor())
            .expect("dS")
            .flatten_all()
            .expect("f")
            .to_vec1::<f64>()
            .expect("dS");
        g.extend(grads.get(mv.as_tensor()).expect("dm").to_vec1::<f64>().expect("dm"));
        (cov, g)
    };
    let (a, ga) = run(&fused);
    let (b, gb) = run(&plain);
    for (x, y) in a.iter().zip(&b).chain(ga.iter().zip(&gb)) {
        assert!((x - y).abs() < 1e-8 * (1.0 + x.abs()), "fused {x} vs plain {y}");
    }
}

#[test]
fn the_diagonal_covariance_keeps_the_exact_mean_variances_and_cross_covariance() {
    let gp = trained_gp(40, 23);
    let full = dynamics_tensors(&gp).expect("tensors");
    let diagonal = pilco::cascade::dynamics_tensors_with(&gp, pilco::Covariance::Diagonal).expect("tensors");
    let x = Gaussian::new(&[0.2, 0.9, -0.3], &[0.5, 0.2, 0.1, 0.2, 0.3, 0.05, 0.1, 0.05, 0.4]).expect("x");
    let values = |g: &pilco::moments::GpTensors| {
        let p = gp_moments(g, &x).expect("moments");
        let flat = |t: &candle_core::Tensor| t.flatten_all().expect("f").to_vec1::<f64>().expect("v");
        (flat(&p.mean), flat(&p.cov), flat(&p.v))
    };
    let (fm, fc, fv) = values(&full);
    let (dm, dc, dv) = values(&diagonal);
    let e = fm.len();
    assert!(e > 1, "the test needs several outputs");
    for (a, b) in fm.iter().zip(&dm).chain(fv.iter().zip(&dv)) {
        assert!((a - b).abs() < 1e-10, "mean or cross-covariance {a} vs {b}");
    }
    // Off the diagonal: the part explained by the input, Vᵀ S V.
    let sx = [0.5, 0.2, 0.1, 0.2, 0.3, 0.05, 0.1, 0.05, 0.4];
    let d = 3;
    let mut dropped = 0.0f64;
    for i in 0..e {
        assert!((fc[i * e + i] - dc[i * e + i]).abs() < 1e-10, "variance {i}");
        for j in 0..e {
            if i == j {
                continue;
            }
            let mut lin = 0.0;
            for k in 0..d {
                for l in 0..d {
                    lin += fv[k * e + i] * sx[k * d + l] * fv[l * e + j];
                }
            }
            assert!(
                (dc[i * e + j] - lin).abs() < 1e-10,
                "off-diagonal {i}{j}: {} vs {lin}",
                dc[i * e + j]
            );
            dropped = dropped.max((fc[i * e + j] - lin).abs());
        }
    }
    assert!(
        dropped > 1e-6,
        "the full covariance has residual correlations to drop ({dropped})"
    );
    // The joint belief [x, y] stays positive semi-definite: its Cholesky exists.
    let mut joint = DMatrix::<f64>::zeros(d + e, d + e);
    for k in 0..d {
        for l in 0..d {
            joint[(k, l)] = sx[k * d + l];
        }
        for a in 0..e {
            let c: f64 = (0..d).map(|l| sx[k * d + l] * dv[l * e + a]).sum();
            joint[(k, d + a)] = c;
            joint[(d + a, k)] = c;
        }
    }
    for a in 0..e {
        for b in 0..e {
            joint[(d + a, d + b)] = dc[a * e + b];
        }
    }
    let jitter = DMatrix::<f64>::identity(d + e, d + e) * 1e-12;
    assert!((joint + jitter).cholesky().is_some(), "the joint belief is indefinite");
}

#[test]
fn a_search_asked_to_stop_ends_at_once_with_its_best_point() {
    use pilco::optimize::{minimize, minimize_until};
    use std::cell::Cell;
    // A quadratic bowl: L-BFGS needs a handful of evaluations to reach the bottom.
    let f = |p: &[f64]| -> Result<(f64, Vec<f64>), String> {
        let v = p
            .iter()
            .enumerate()
            .map(|(i, x)| (i as f64 + 1.0) * (x - 1.0).powi(2))
            .sum();
        let g = p
            .iter()
            .enumerate()
            .map(|(i, x)| 2.0 * (i as f64 + 1.0) * (x - 1.0))
            .collect();
        Ok((v, g))
    };
    let start = vec![0.0; 4];
    let full = minimize(f, start.clone(), 100).expect("minimises");
    assert!(full.value < 1e-8 && full.evaluations > 4, "{full:?}");
    let asked = Cell::new(0);
    let stop = || {
        asked.set(asked.get() + 1);
        asked.get() > 3
    };
    let cut = minimize_until(f, start, 100, &stop).expect("stops cleanly");
    assert!(cut.evaluations <= 4, "went on after the stop: {cut:?}");
    assert!(cut.value < 10.0, "kept the best point so far: {cut:?}");
}
