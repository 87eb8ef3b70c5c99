//! Batched matrix inverse and log-determinant as differentiable candle operations.
//!
//! candle has no linear-algebra kernels, and moment matching needs both for the
//! input-dependent matrices `S Λ⁻¹ + I` and `S (Λa⁻¹ + Λb⁻¹) + I`. The forward passes
//! use nalgebra's LU decomposition per matrix; the backward passes are the textbook
//! adjoints (`dA⁻¹ = -A⁻ᵀ G A⁻ᵀ`, `d log|A| = G A⁻ᵀ`), written with candle operations so
//! that they compose with the rest of the graph.

use candle_core::{CpuStorage, CustomOp1, D, Layout, Shape, Tensor, bail};
use nalgebra::DMatrix;

fn matrices(storage: &CpuStorage, layout: &Layout) -> candle_core::Result<(Vec<f64>, usize, usize)> {
    let CpuStorage::F64(data) = storage else {
        bail!("pilco works in f64")
    };
    let Some((start, end)) = layout.contiguous_offsets() else {
        bail!("matrix operations need a contiguous tensor")
    };
    let dims = layout.dims();
    if dims.len() < 2 || dims[dims.len() - 1] != dims[dims.len() - 2] {
        bail!("expected a batch of square matrices, got shape {dims:?}")
    }
    let d = dims[dims.len() - 1];
    let data = data[start..end].to_vec();
    let batch = if d == 0 { 0 } else { data.len() / (d * d) };
    Ok((data, d, batch))
}

struct Inverse;

impl CustomOp1 for Inverse {
    fn name(&self) -> &'static str {
        "pilco-inverse"
    }

    fn cpu_fwd(&self, storage: &CpuStorage, layout: &Layout) -> candle_core::Result<(CpuStorage, Shape)> {
        let (data, d, batch) = matrices(storage, layout)?;
        let mut out = Vec::with_capacity(data.len());
        for k in 0..batch {
            let m = DMatrix::from_row_slice(d, d, &data[k * d * d..(k + 1) * d * d]);
            let Some(inv) = m.lu().try_inverse() else {
                bail!("singular matrix in moment matching")
            };
            out.extend(inv.transpose().iter().copied());
        }
        Ok((CpuStorage::F64(out), layout.shape().clone()))
    }

    fn bwd(&self, _arg: &Tensor, res: &Tensor, grad: &Tensor) -> candle_core::Result<Option<Tensor>> {
        let rt = res.transpose(D::Minus2, D::Minus1)?.contiguous()?;
        Ok(Some(rt.matmul(&grad.contiguous()?)?.matmul(&rt)?.neg()?))
    }
}

struct LogDet;

impl CustomOp1 for LogDet {
    fn name(&self) -> &'static str {
        "pilco-logdet"
    }

    fn cpu_fwd(&self, storage: &CpuStorage, layout: &Layout) -> candle_core::Result<(CpuStorage, Shape)> {
        let (data, d, batch) = matrices(storage, layout)?;
        let mut out = Vec::with_capacity(batch);
        for k in 0..batch {
            let m = DMatrix::from_row_slice(d, d, &data[k * d * d..(k + 1) * d * d]);
            let lu = m.lu();
            let u = lu.u();
            let mut sign = 1.0;
            let mut log = 0.0;
            for i in 0..d {
                let v = u[(i, i)];
                if v == 0.0 {
                    bail!("singular matrix in moment matching")
                }
                sign *= v.signum();
                log += v.abs().ln();
            }
            if lu.p().determinant::<f64>() * sign <= 0.0 {
                bail!("a matrix that must have a positive determinant does not")
            }
            out.push(log);
        }
        let dims = layout.dims();
        Ok((CpuStorage::F64(out), Shape::from(&dims[..dims.len() - 2])))
    }

    fn bwd(&self, arg: &Tensor, _res: &Tensor, grad: &Tensor) -> candle_core::Result<Option<Tensor>> {
        let inv_t = inv(arg)?.transpose(D::Minus2, D::Minus1)?;
        let g = grad.unsqueeze(D::Minus1)?.unsqueeze(D::Minus1)?;
        Ok(Some(inv_t.broadcast_mul(&g)?))
    }
}

/// The inverse of each square matrix in the last two dimensions.
pub fn inv(a: &Tensor) -> candle_core::Result<Tensor> {
    a.contiguous()?.apply_op1(Inverse)
}

/// `log det` of each square matrix in the last two dimensions (each must have a
/// positive determinant); the result drops those two dimensions.
pub fn logdet(a: &Tensor) -> candle_core::Result<Tensor> {
    a.contiguous()?.apply_op1(LogDet)
}

/// The transpose of the last two dimensions, made contiguous.
pub fn tr(a: &Tensor) -> candle_core::Result<Tensor> {
    a.transpose(D::Minus2, D::Minus1)?.contiguous()
}

/// An f64 tensor from a nalgebra matrix (row-major in candle).
pub fn tensor(m: &DMatrix<f64>) -> candle_core::Result<Tensor> {
    Tensor::from_vec(
        m.transpose().as_slice().to_vec(),
        (m.nrows(), m.ncols()),
        &candle_core::Device::Cpu,
    )
}

/// An f64 vector tensor.
pub fn vector(v: &[f64]) -> candle_core::Result<Tensor> {
    Tensor::from_slice(v, v.len(), &candle_core::Device::Cpu)
}

/// The identity as an f64 tensor.
pub fn eye(n: usize) -> candle_core::Result<Tensor> {
    Tensor::eye(n, candle_core::DType::F64, &candle_core::Device::Cpu)
}
