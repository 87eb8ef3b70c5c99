//! The dynamics model's second moments as one fused operation.
//!
//! For output pair `(a, b)` moment matching needs
//! `Σ_ij β_ai β_bj L_ij` and, on the diagonal, `Σ_ij K̃⁻¹_ij L_ij`, with
//! `L_ij = exp(2 aq_i · ib_j + ra_i + rb_j)`. Written as candle operations this
//! materialises half a dozen `(pairs, n, n)` tensors per step and as many again in
//! the backward pass; here each pair's `n × n` block lives only in its own task's
//! buffer (its products by matrixmultiply, through nalgebra), the pairs run in
//! parallel, and the backward pass is the closed form below. The model's `β` and `K̃⁻¹` do not depend on the
//! policy, so they are constants of the operation.

use candle_core::{CpuStorage, CustomOp3, Layout, Shape, Tensor, bail};
use nalgebra::{DMatrix, DMatrixView};
use rayon::prelude::*;
use std::sync::{Arc, Mutex};

/// The constant weights of every output pair.
#[derive(Debug)]
pub struct PairWeights {
    /// `β_a` of each pair, `(p, n)` row-major.
    pub beta_a: Vec<f64>,
    /// `β_b` of each pair, `(p, n)`.
    pub beta_b: Vec<f64>,
    /// `K̃⁻¹` of the output, for diagonal pairs only, `(n, n)` each.
    pub ik: Vec<Option<Vec<f64>>>,
    /// Centres.
    pub n: usize,
}

/// `(aq (p, n, d), ib (p, n, d), r (p, 2, n)) → (p, 2)`.
///
/// One operation per prediction step: the forward pass keeps each pair's `L` block
/// for the backward pass, which then needs no second pass of `n²` exponentials
/// (they were most of an evaluation's time). The blocks are released when the
/// backward pass has used them, or with the graph.
#[derive(Debug)]
pub struct SecondMoments {
    weights: Arc<PairWeights>,
    blocks: Mutex<Option<Vec<DMatrix<f64>>>>,
}

impl SecondMoments {
    /// The operation for one step on the model's constant weights.
    pub fn new(weights: Arc<PairWeights>) -> SecondMoments {
        SecondMoments {
            weights,
            blocks: Mutex::new(None),
        }
    }
}

fn slice<'a>(s: &'a CpuStorage, l: &Layout) -> candle_core::Result<&'a [f64]> {
    let CpuStorage::F64(v) = s else {
        bail!("pilco works in f64")
    };
    let Some((a, b)) = l.contiguous_offsets() else {
        bail!("fused second moments need contiguous inputs")
    };
    Ok(&v[a..b])
}

impl SecondMoments {
    /// Pair `k`'s `L` (column-major `n × n`, `L[i + j n] = L_ij`) and its factors
    /// viewed as `d × n` (column `i` is row `i` of the row-major input).
    fn block<'a>(
        &self,
        k: usize,
        d: usize,
        aq: &'a [f64],
        ib: &'a [f64],
        r: &[f64],
    ) -> (DMatrix<f64>, DMatrixView<'a, f64>, DMatrixView<'a, f64>) {
        let n = self.weights.n;
        let a = DMatrixView::from_slice(&aq[k * n * d..(k + 1) * n * d], d, n);
        let b = DMatrixView::from_slice(&ib[k * n * d..(k + 1) * n * d], d, n);
        let ra = &r[k * 2 * n..k * 2 * n + n];
        let rb = &r[k * 2 * n + n..(k + 1) * 2 * n];
        let mut l = a.transpose() * b;
        for (mut col, rbj) in l.column_iter_mut().zip(rb) {
            for (v, rai) in col.iter_mut().zip(ra) {
                *v = (2.0 * *v + rai + rbj).exp();
            }
        }
        (l, a, b)
    }
}

impl CustomOp3 for SecondMoments {
    fn name(&self) -> &'static str {
        "pilco-second-moments"
    }

    fn cpu_fwd(
        &self,
        s1: &CpuStorage,
        l1: &Layout,
        s2: &CpuStorage,
        l2: &Layout,
        s3: &CpuStorage,
        l3: &Layout,
    ) -> candle_core::Result<(CpuStorage, Shape)> {
        let (aq, ib, r) = (slice(s1, l1)?, slice(s2, l2)?, slice(s3, l3)?);
        let dims = l1.dims();
        let (p, n, d) = (dims[0], dims[1], dims[2]);
        let w = &self.weights;
        if n != w.n || l2.dims() != dims || w.beta_a.len() != p * n || l3.dims() != [p, 2, n] {
            bail!("fused second moments: shapes do not match the model")
        }
        let out: Vec<([f64; 2], DMatrix<f64>)> = (0..p)
            .into_par_iter()
            .map(|k| {
                let (ba, bb) = (&w.beta_a[k * n..(k + 1) * n], &w.beta_b[k * n..(k + 1) * n]);
                let (l, _, _) = self.block(k, d, aq, ib, r);
                let s0: f64 = l
                    .column_iter()
                    .zip(bb)
                    .map(|(col, bj)| bj * col.iter().zip(ba).map(|(v, b)| v * b).sum::<f64>())
                    .sum();
                // K̃⁻¹ is symmetric, so its row-major and column-major layouts agree.
                let s1 = w.ik[k]
                    .as_deref()
                    .map_or(0.0, |ik| l.iter().zip(ik).map(|(v, k)| v * k).sum());
                ([s0, s1], l)
            })
            .collect();
        let (sums, blocks): (Vec<[f64; 2]>, Vec<DMatrix<f64>>) = out.into_iter().unzip();
        *self.blocks.lock().expect("blocks") = Some(blocks);
        Ok((
            CpuStorage::F64(sums.into_iter().flatten().collect()),
            Shape::from((p, 2)),
        ))
    }

    fn bwd(
        &self,
        a1: &Tensor,
        a2: &Tensor,
        a3: &Tensor,
        _res: &Tensor,
        grad: &Tensor,
    ) -> candle_core::Result<(Option<Tensor>, Option<Tensor>, Option<Tensor>)> {
        let (p, n, d) = a1.dims3()?;
        let aq = a1.flatten_all()?.to_vec1::<f64>()?;
        let ib = a2.flatten_all()?.to_vec1::<f64>()?;
        let r = a3.flatten_all()?.to_vec1::<f64>()?;
        let g = grad.flatten_all()?.to_vec1::<f64>()?;
        let w = &self.weights;
        let cached: Vec<Option<DMatrix<f64>>> = match self.blocks.lock().expect("blocks").take() {
            Some(blocks) if blocks.len() == p => blocks.into_iter().map(Some).collect(),
            _ => (0..p).map(|_| None).collect(),
        };
        let parts: Vec<(Vec<f64>, Vec<f64>, Vec<f64>)> = cached
            .into_par_iter()
            .enumerate()
            .map(|(k, block)| {
                let (ba, bb) = (&w.beta_a[k * n..(k + 1) * n], &w.beta_b[k * n..(k + 1) * n]);
                let ik = w.ik[k].as_deref();
                let (g0, g1) = (g[2 * k], g[2 * k + 1]);
                let (mut gl, a, b) = match block {
                    Some(l) => {
                        let a = DMatrixView::from_slice(&aq[k * n * d..(k + 1) * n * d], d, n);
                        let b = DMatrixView::from_slice(&ib[k * n * d..(k + 1) * n * d], d, n);
                        (l, a, b)
                    }
                    None => self.block(k, d, &aq, &ib, &r),
                };
                let mut gr = vec![0.0; 2 * n];
                for j in 0..n {
                    for i in 0..n {
                        let wij = g0 * ba[i] * bb[j] + ik.map_or(0.0, |ik| g1 * ik[i * n + j]);
                        let v = gl[(i, j)] * wij;
                        gl[(i, j)] = v;
                        gr[i] += v;
                        gr[n + j] += v;
                    }
                }
                // d/d aq_i = 2 Σ_j G_ij ib_j, d/d ib_j = 2 Σ_i G_ij aq_i (as d × n, column-major).
                let gaq = (b * gl.transpose()) * 2.0;
                let gib = (a * &gl) * 2.0;
                (gaq.as_slice().to_vec(), gib.as_slice().to_vec(), gr)
            })
            .collect();
        let mut gaq = Vec::with_capacity(p * n * d);
        let mut gib = Vec::with_capacity(p * n * d);
        let mut gr = Vec::with_capacity(p * 2 * n);
        for (a, b, c) in parts {
            gaq.extend(a);
            gib.extend(b);
            gr.extend(c);
        }
        let dev = a1.device();
        Ok((
            Some(Tensor::from_vec(gaq, (p, n, d), dev)?),
            Some(Tensor::from_vec(gib, (p, n, d), dev)?),
            Some(Tensor::from_vec(gr, (p, 2, n), dev)?),
        ))
    }
}
