//! The variational companion of the engine: the fundamental matrix of the P oscillatory
//! states over a communication step (the monodromy matrix of the step), the derivative
//! of the step's end state with respect to one parameter, and the Lyapunov spectrum by
//! QR re-orthonormalisation of the same matrix (model.md §16).
//!
//! Model-agnostic and FMI-free: the model integrates the block beside its reference state
//! ([`crate::engine::Dynamics::advance_variational`]); this module owns its layout, its
//! start values, the re-orthonormalisation and its place in the serialized state.
#![forbid(unsafe_code)]

use crate::engine::Numerics;
use crate::slave::{Reader, SlaveError, Writer};
use crate::variables::{real_output, Causality, ModelInfo, VarType, Variability, Variable};

/// `monodromy[i,j]` (i, j from 1) is `MONODROMY_BASE + (i-1) P + (j-1)`.
pub const MONODROMY_BASE: u32 = 10101;
/// `parameter_derivative[i]` is `PARAMETER_DERIVATIVE_BASE + i - 1`.
pub const PARAMETER_DERIVATIVE_BASE: u32 = 10601;
/// `lyapunov_spectrum_sum[i]` is `SPECTRUM_BASE + i - 1`.
pub const SPECTRUM_BASE: u32 = 10701;
/// Relative half width ε/max(|p|, 1) of the central difference of [`Sensitivity`].
pub const SENSITIVITY_STEP: f64 = 1e-5;

/// How many output variables the companion has for `p` oscillatory states.
pub const fn table_len(p: usize) -> usize {
    p * p + 2 * p
}

/// The companion's outputs for `P` oscillatory states (`L` = [`table_len`]`(P)`), in
/// ascending value references, named by `monodromy`, `derivative` and `spectrum`.
pub const fn output_table<const P: usize, const L: usize>(
    monodromy: &[[&'static str; P]; P],
    derivative: &[&'static str; P],
    spectrum: &[&'static str; P],
) -> [Variable; L] {
    assert!(L == table_len(P), "variational table size");
    let mut out = [real_output("", None, None, ""); L];
    let mut n = 0;
    let mut i = 0;
    while i < P {
        let mut j = 0;
        while j < P {
            out[n] = real_output(monodromy[i][j], None, None, "Monodromy matrix of the last doStep (with monodromy = true): d state[i](end)/d state[j](start), the start held at the step's start time; the identity before the first such step");
            out[n].vr = MONODROMY_BASE + (i * P + j) as u32;
            n += 1;
            j += 1;
        }
        i += 1;
    }
    let mut i = 0;
    while i < P {
        out[n] = real_output(derivative[i], None, None, "d state[i](end)/d p over the last doStep (with monodromy = true) for the parameter p whose value reference is monodromy_parameter, the start state and the step's span held; 0 without one");
        out[n].vr = PARAMETER_DERIVATIVE_BASE + i as u32;
        n += 1;
        i += 1;
    }
    let mut i = 0;
    while i < P {
        out[n] = real_output(spectrum[i], None, None, "Running sum of ln R_ii of Lyapunov exponent i (with lyapunov = 3; QR re-orthonormalisation once per mesh period and at each communication point): lambda_i = lyapunov_spectrum_sum[i]/lyapunov_time");
        out[n].vr = SPECTRUM_BASE + i as u32;
        n += 1;
        i += 1;
    }
    out
}

/// The value of the companion output `vr` for `p` oscillatory states (None if `vr` is
/// not one): without a companion yet, the identity, zero derivatives and sums.
pub fn output(v: Option<&Variational>, p: usize, vr: u32) -> Option<f64> {
    let at = |base: u32, len: usize| {
        vr.checked_sub(base)
            .map(|i| i as usize)
            .filter(|&i| i < len)
    };
    if let Some(k) = at(MONODROMY_BASE, p * p) {
        let (i, j) = (k / p, k % p);
        return Some(v.map_or(if i == j { 1.0 } else { 0.0 }, |v| v.monodromy(i, j)));
    }
    if let Some(i) = at(PARAMETER_DERIVATIVE_BASE, p) {
        return Some(v.map_or(0.0, |v| v.parameter_derivative(i)));
    }
    at(SPECTRUM_BASE, p).map(|i| v.map_or(0.0, |v| v.sums[i]))
}

/// Checks the variational settings of `numerics` for a model described by `info`:
/// `monodromy_parameter` names a tunable Real parameter or a Real input, and the monodromy
/// matrix is asked for in time excitation only (`angle_excitation` false).
pub fn check_settings(
    info: &ModelInfo,
    numerics: &Numerics,
    angle_excitation: bool,
) -> Result<(), String> {
    check_parameter(info, numerics.monodromy_parameter)?;
    if numerics.monodromy && angle_excitation {
        return Err("monodromy = true needs time excitation (excitation = 1): in angle excitation the oscillatory states are coupled to the gear rotation, which is not among state[1..22], so their map has no monodromy matrix of its own".into());
    }
    Ok(())
}

/// Whether `vr` may be `monodromy_parameter` (0, or a tunable Real parameter or a Real
/// input: those leave the natural frequency, and so a step's dimensionless span, alone).
pub fn check_parameter(info: &ModelInfo, vr: i32) -> Result<(), String> {
    let allowed = |v: &&Variable| {
        v.ty == VarType::Real
            && (v.causality == Causality::Input
                || (v.causality == Causality::Parameter && v.variability == Variability::Tunable))
    };
    if vr == 0
        || u32::try_from(vr)
            .ok()
            .and_then(|vr| info.variable(vr))
            .is_some_and(|v| allowed(&v))
    {
        return Ok(());
    }
    let names: Vec<String> = info
        .variables
        .iter()
        .filter(allowed)
        .map(|v| format!("{} ({})", v.vr, v.name))
        .collect();
    Err(format!(
        "monodromy_parameter = {vr} names no tunable Real parameter or Real input: allowed 0 (none) or {}",
        names.join(", ")
    ))
}

/// A model built at a parameter value moved up and down, for the explicit derivative
/// ∂f/∂p of the vector field by a central difference (exact for a field affine or
/// quadratic in p at a fixed contact mode, which every parameter the FMUs offer is
/// except the mesh phasings ψₖ: there it is second order in the width).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sensitivity<M> {
    /// The model at p + ε.
    pub plus: M,
    /// The model at p − ε.
    pub minus: M,
    /// 2ε.
    pub width: f64,
}

/// Layout of the block of `P` oscillatory states: the fundamental matrix Φ (P × P, column
/// j the image of direction j, i.e. Φ[i, j] at `j P + i`), the parameter derivative ∂x/∂p
/// (P), and the derivative of the mesh phase with respect to the parameter (1).
pub const fn block_len(p: usize) -> usize {
    p * p + p + 1
}

/// The companion's state: the block and the spectrum's running sums.
#[derive(Debug, Clone, PartialEq)]
pub struct Variational {
    /// Oscillatory dimension P.
    pub dim: usize,
    /// Φ, ∂x/∂p, ∂φ/∂p (see [`block_len`]).
    pub block: Vec<f64>,
    /// Σ ln Rᵢᵢ of each re-orthonormalisation, per exponent `[-]`.
    pub sums: Vec<f64>,
    /// Dimensionless time since the last re-orthonormalisation `[-]`.
    pub since_qr: f64,
}

impl Variational {
    /// Φ = I, ∂x/∂p = 0, sums 0.
    pub fn new(dim: usize) -> Self {
        let mut v = Self {
            dim,
            block: vec![0.0; block_len(dim)],
            sums: vec![0.0; dim],
            since_qr: 0.0,
        };
        v.restart();
        v
    }

    /// Φ = I and the parameter derivatives 0 (the start of a step's monodromy matrix);
    /// the sums are kept.
    pub fn restart(&mut self) {
        let p = self.dim;
        self.block.fill(0.0);
        for j in 0..p {
            self.block[j * p + j] = 1.0;
        }
        self.since_qr = 0.0;
    }

    /// Φ[i, j] = ∂xᵢ(end)/∂xⱼ(start).
    pub fn monodromy(&self, i: usize, j: usize) -> f64 {
        self.block[j * self.dim + i]
    }

    /// ∂xᵢ(end)/∂p.
    pub fn parameter_derivative(&self, i: usize) -> f64 {
        self.block[self.dim * self.dim + i]
    }

    /// Re-orthonormalises the columns of Φ by modified Gram–Schmidt (Φ = QR, Φ ← Q) and adds
    /// ln Rⱼⱼ to `sums[j]` (Benettin, Galgani, Giorgilli, Strelcyn, Meccanica 15 (1980) 9–20
    /// and 21–30; Wolf, Swift, Swinney, Vastano, Physica D 16 (1985) 285–317).
    pub fn orthonormalize(&mut self) {
        orthonormalize(&mut self.block, self.dim, &mut self.sums);
        self.since_qr = 0.0;
    }

    /// Whether every value is finite.
    pub fn is_finite(&self) -> bool {
        self.block.iter().chain(&self.sums).all(|v| v.is_finite()) && self.since_qr.is_finite()
    }

    /// Appends the companion (a flag, then its values).
    pub fn encode(v: Option<&Self>, w: &mut Writer<'_>) {
        w.bool(v.is_some());
        if let Some(v) = v {
            w.u64(v.dim as u64);
            w.f64s(&v.block);
            w.f64s(&v.sums);
            w.f64(v.since_qr);
        }
    }

    /// Reads what [`Variational::encode`] wrote for a model of oscillatory dimension `dim`.
    pub fn decode(r: &mut Reader<'_>, dim: usize) -> Result<Option<Self>, SlaveError> {
        if !r.bool()? {
            return Ok(None);
        }
        let n = r.u64()?;
        if n != dim as u64 {
            return Err(SlaveError::Decode(format!(
                "a variational block of dimension {n}, the model has {dim}"
            )));
        }
        let mut v = Self::new(dim);
        r.f64s(&mut v.block)?;
        r.f64s(&mut v.sums)?;
        v.since_qr = r.f64()?;
        if !v.is_finite() || v.since_qr < 0.0 {
            return Err(SlaveError::Decode("variational block out of range".into()));
        }
        Ok(Some(v))
    }
}

/// Modified Gram–Schmidt on the `p` columns of length `p` at the start of `block`
/// (column j at `j p`), adding ln of each column's norm before normalisation to `sums`.
pub fn orthonormalize(block: &mut [f64], p: usize, sums: &mut [f64]) {
    #[allow(clippy::needless_range_loop)] // index form of the elimination / Gram-Schmidt
    for j in 0..p {
        let (done, rest) = block.split_at_mut(j * p);
        let col = &mut rest[..p];
        for k in 0..j {
            let q = &done[k * p..(k + 1) * p];
            let r: f64 = q.iter().zip(col.iter()).map(|(a, b)| a * b).sum();
            col.iter_mut().zip(q).for_each(|(c, a)| *c -= r * a);
        }
        let norm = col.iter().map(|c| c * c).sum::<f64>().sqrt();
        if norm > 0.0 && norm.is_finite() {
            sums[j] += norm.ln();
            col.iter_mut().for_each(|c| *c /= norm);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gram_schmidt_gives_orthonormal_columns_and_the_log_of_the_determinant() {
        let p = 4;
        let mut block: Vec<f64> = (0..p * p)
            .map(|k| ((k * 7 + 3) % 11) as f64 - 5.0 + if k % 5 == 0 { 4.0 } else { 0.0 })
            .collect();
        // det by Gaussian elimination with partial pivoting.
        let mut a: Vec<Vec<f64>> = (0..p)
            .map(|i| (0..p).map(|j| block[j * p + i]).collect())
            .collect();
        let mut det = 1.0;
        for c in 0..p {
            let piv = (c..p)
                .max_by(|&x, &y| a[x][c].abs().total_cmp(&a[y][c].abs()))
                .expect("rows");
            if piv != c {
                a.swap(piv, c);
                det = -det;
            }
            det *= a[c][c];
            for r in c + 1..p {
                let f = a[r][c] / a[c][c];
                #[allow(clippy::needless_range_loop)]
                // index form of the elimination / Gram-Schmidt
                for k in c..p {
                    a[r][k] -= f * a[c][k];
                }
            }
        }
        let mut sums = vec![0.0; p];
        orthonormalize(&mut block, p, &mut sums);
        let total: f64 = sums.iter().sum();
        assert!(
            (total - det.abs().ln()).abs() < 1e-12,
            "{total} vs {}",
            det.abs().ln()
        );
        for j in 0..p {
            for k in 0..p {
                let d: f64 = (0..p).map(|i| block[j * p + i] * block[k * p + i]).sum();
                let want = if j == k { 1.0 } else { 0.0 };
                assert!((d - want).abs() < 1e-13, "q{j}.q{k} = {d}");
            }
        }
    }
}
