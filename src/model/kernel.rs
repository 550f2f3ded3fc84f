//! One Gill substep of the reduced model (model.md §7, §10), fused and written once for any
//! [`Lane`] type: `f64` for a single trajectory, [`crate::solver::Lanes`] for several
//! independent ones in lockstep (each lane with its own coefficients). Both run literally
//! the same operations, so lane `k` of a lockstep substep gives the bits of the
//! single-trajectory substep with lane `k`'s coefficients.
//!
//! The substep evaluates the field four times as [`crate::solver::gill_step`] does, with
//! savings that are not arithmetic of the model:
//! - in time excitation the mesh phase advances at the constant rate ω, so the sines and
//!   cosines at the stage nodes c = ½ and c = 1 are rotations of those at the start by the
//!   angles ½hω and hω (whose sines and cosines are computed once per step size): one
//!   sine/cosine pair per substep instead of four (equal to the per-stage values to a few
//!   units in the last place);
//! - fixed-size arrays throughout, no copies of the state per stage, and nothing initialised
//!   per substep ([`Stages`]);
//! - products made once: the gains times the projections per model
//!   (`ReducedGear::gain_u`), and Gill's weight 1/6 of both k₁ and k₄ applied to their sum
//!   (9 products per evaluation and one per state fewer: 61 of a plain substep's).

use super::dynamics::{state::*, ReducedGear, NQ, NX, NY};
use super::parameters::Excitation;
use crate::solver::{each_index, Lane, StepCache, GILL};

/// Translations mesh 1–3 and mesh 2–3 act on, in the order of
/// [`super::dynamics`]' projections.
const DOT13: [usize; 6] = [0, 1, 2, 6, 7, 8];
const DOT23: [usize; 6] = [4, 3, 5, 6, 7, 8];

/// The reduced model's coefficients, one value per lane.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Coeffs<L> {
    /// Angle (true) or time (false) excitation; the same for every lane.
    pub angle: bool,
    /// ψ₁ = ψ₂ in every lane: one sine per phase serves both meshes.
    pub same_phase: bool,
    pub(crate) psi: [L; 2],
    pub(crate) mk: L,
    pub(crate) b: L,
    pub(crate) stiffness_ratio: [L; 2],
    pub(crate) damping: [L; 2],
    /// −load_hat (negated once here: the same bits as negating at each use).
    pub(crate) neg_load_hat: L,
    pub(crate) torque_gain: L,
    /// (z₃ · torque_gain), for the tangent's forcing in angle excitation.
    pub(crate) z3_torque_gain: L,
    pub(crate) en: L,
    /// En ω², the time-excitation forcing amplitude.
    pub(crate) en_w2: L,
    pub(crate) z3: L,
    pub(crate) omega: L,
    pub(crate) s_hat: [L; 2],
    /// −2 ξ_b ω of each coordinate (negated once here).
    pub(crate) neg_two_xi_b_omega: [L; 9],
    pub(crate) omega_sq: [L; 9],
    pub(crate) u: [[L; 9]; 2],
    /// gainₖ uⱼₖ (`ReducedGear::gain_u`): the mesh forces' coefficients in the
    /// accelerations, one product per coordinate and evaluation saved.
    pub(crate) gain_u: [[L; 9]; 2],
    pub(crate) direct: [L; 2],
    pub(crate) cross: L,
}

impl Coeffs<f64> {
    /// The coefficients of `g` (the values [`ReducedGear`]'s own field uses).
    pub fn of(g: &ReducedGear) -> Self {
        let p = &g.params;
        let z3 = f64::from(p.z3);
        Self {
            angle: p.excitation == Excitation::Angle,
            same_phase: p.psi[0] == p.psi[1],
            psi: p.psi,
            mk: p.mk,
            b: p.b,
            stiffness_ratio: g.stiffness_ratio,
            damping: g.damping,
            neg_load_hat: -g.load_hat,
            torque_gain: g.torque_gain,
            z3_torque_gain: z3 * g.torque_gain,
            en: p.en,
            en_w2: p.en * (p.omega * p.omega),
            z3,
            omega: p.omega,
            s_hat: g.s_hat,
            neg_two_xi_b_omega: g.two_xi_b_omega.map(|v| -v),
            omega_sq: g.omega_sq,
            u: g.u,
            gain_u: g.gain_u,
            direct: g.direct,
            cross: g.cross,
        }
    }
}

impl<L: Lane> Coeffs<L> {
    /// Lane `k` of `self` set from `c` (excitation and phase flags must agree).
    pub fn set_lane(&mut self, k: usize, c: &Coeffs<f64>) {
        macro_rules! put {
            ($($f:ident),*) => { $( self.$f.set(k, c.$f); )* };
        }
        macro_rules! put_arr {
            ($($f:ident),*) => { $( for (d, s) in self.$f.iter_mut().zip(c.$f) { d.set(k, s); } )* };
        }
        macro_rules! put_rows {
            ($($f:ident),*) => { $( for (du, su) in self.$f.iter_mut().zip(c.$f) {
                for (d, s) in du.iter_mut().zip(su) { d.set(k, s); }
            } )* };
        }
        put!(
            mk,
            b,
            neg_load_hat,
            torque_gain,
            z3_torque_gain,
            en,
            en_w2,
            z3,
            omega,
            cross
        );
        put_arr!(
            psi,
            stiffness_ratio,
            damping,
            s_hat,
            neg_two_xi_b_omega,
            omega_sq,
            direct
        );
        put_rows!(u, gain_u);
    }

    /// Every lane set from `c`.
    pub fn splat(c: &Coeffs<f64>) -> Self {
        let s = L::splat;
        let a2 = |a: [f64; 2]| a.map(s);
        let a9 = |a: [f64; 9]| a.map(s);
        Self {
            angle: c.angle,
            same_phase: c.same_phase,
            psi: a2(c.psi),
            mk: s(c.mk),
            b: s(c.b),
            stiffness_ratio: a2(c.stiffness_ratio),
            damping: a2(c.damping),
            neg_load_hat: s(c.neg_load_hat),
            torque_gain: s(c.torque_gain),
            z3_torque_gain: s(c.z3_torque_gain),
            en: s(c.en),
            en_w2: s(c.en_w2),
            z3: s(c.z3),
            omega: s(c.omega),
            s_hat: a2(c.s_hat),
            neg_two_xi_b_omega: a9(c.neg_two_xi_b_omega),
            omega_sq: a9(c.omega_sq),
            u: c.u.map(a9),
            gain_u: c.gain_u.map(a9),
            direct: a2(c.direct),
            cross: s(c.cross),
        }
    }
}

/// Sines and cosines of the two mesh phases φ + ψₖ.
#[derive(Debug, Clone, Copy)]
pub struct Phases<L> {
    pub sin: [L; 2],
    pub cos: [L; 2],
}

/// Sines and cosines of the rotation angles ½hω and hω of a step of size `h` (the
/// [`StepCache`] a reduced-model system keeps; `h` NaN: none yet).
pub type Rotation<L> = StepCache<L>;

/// The rotations of a step `h` at rate `c.omega`.
#[inline(always)]
fn rotation<L: Lane>(c: &Coeffs<L>, h: L) -> Rotation<L> {
    let (s1, c1) = (L::splat(0.5) * h * c.omega).phase_sin_cos();
    let (s2, c2) = (h * c.omega).phase_sin_cos();
    StepCache {
        h,
        sin: [s1, s2],
        cos: [c1, c2],
    }
}

/// What the substep integrates beside the reference (25 states).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Kind<L> {
    /// Nothing: 25 states.
    Plain,
    /// A second trajectory's 22 oscillatory states (47 states).
    Pair,
    /// A tangent vector (47 states) with the dead-zone slopes given (those of a located
    /// piece's contact state) or, if None, taken from the reference at each stage.
    Tangent(Option<[L; 2]>),
}

#[inline(always)]
fn phases<L: Lane>(c: &Coeffs<L>, phi: L) -> Phases<L> {
    let (s1, c1) = (phi + c.psi[0]).phase_sin_cos();
    if c.same_phase {
        return Phases {
            sin: [s1, s1],
            cos: [c1, c1],
        };
    }
    let (s2, c2) = (phi + c.psi[1]).phase_sin_cos();
    Phases {
        sin: [s1, s2],
        cos: [c1, c2],
    }
}

#[inline(always)]
fn rotate<L: Lane>(p: &Phases<L>, r: &Rotation<L>, j: usize) -> Phases<L> {
    let (sd, cd) = (r.sin[j], r.cos[j]);
    let mut out = *p;
    for k in 0..2 {
        out.sin[k] = p.sin[k] * cd + p.cos[k] * sd;
        out.cos[k] = p.cos[k] * cd - p.sin[k] * sd;
    }
    out
}

/// The 22 derivatives of the oscillator `q`: the rates (copied) and the accelerations of
/// the 11 coordinates, as `ReducedGear::accelerations` computes them (the gains times the
/// projections made once per model: nine products fewer per evaluation). The copies are
/// interleaved with the accelerations in straight-line code, not a loop: the compiler may
/// turn a loop's copies (or a block copy) into a call to `memcpy`, with a spill of every
/// vector register around it (10 % of a four-lane AVX2 substep's instructions in one version
/// of this code).
#[inline(always)]
fn derivatives<L: Lane>(c: &Coeffs<L>, q: &[L], p: [L; 2], forcing: [L; 2], dq: &mut [L]) {
    let (rates, acc) = dq[..NX].split_at_mut(NQ);
    macro_rules! coordinate {
        ($($k:literal)*) => { $( {
            let k: usize = $k;
            rates[k] = q[X_RATE + k];
            // gainₖ times the mesh forces' share of coordinate k.
            let load = match k {
                0..=2 => c.gain_u[0][k] * p[0],
                3..=5 => c.gain_u[1][k] * p[1],
                _ => c.gain_u[0][k] * p[0] + c.gain_u[1][k] * p[1],
            };
            acc[k] = c.neg_two_xi_b_omega[k] * q[X_RATE + k] - c.omega_sq[k] * q[X + k] - load;
        } )* };
    }
    coordinate!(0 1 2 3 4 5 6 7 8);
    rates[9] = q[X_RATE + 9];
    rates[10] = q[X_RATE + 10];
    let mut dot = [L::splat(0.0); 2];
    for n in 0..6 {
        dot[0] = dot[0] + c.u[0][DOT13[n]] * acc[DOT13[n]];
        dot[1] = dot[1] + c.u[1][DOT23[n]] * acc[DOT23[n]];
    }
    acc[9] = dot[0] + forcing[0] - c.direct[0] * p[0] - c.cross * p[1];
    acc[10] = dot[1] + forcing[1] - c.direct[1] * p[1] - c.cross * p[0];
}

/// The oscillator (22 states `q` → `dq`) at gear speed θ₃′; returns θ₃″ and the factors
/// 1 + m_k sin(φ + ψₖ).
#[inline(always)]
fn oscillator<L: Lane>(
    c: &Coeffs<L>,
    q: &[L],
    theta3_rate: L,
    ph: &Phases<L>,
    dq: &mut [L],
) -> (L, [L; 2]) {
    let one = L::splat(1.0);
    let mut p = [L::splat(0.0); 2];
    let mut modulation = [one; 2];
    for k in 0..2 {
        modulation[k] = one + c.mk * ph.sin[k];
        p[k] = c.stiffness_ratio[k] * modulation[k] * q[D13 + k].dead_zone(c.b)
            + c.damping[k] * q[D13_RATE + k];
    }
    let theta3_acc = c.neg_load_hat + c.torque_gain * (p[0] + p[1]);
    let e = if c.angle {
        let (w, a) = (c.z3 * theta3_rate, c.z3 * theta3_acc);
        [
            -c.en * (a * ph.cos[0] - w * w * ph.sin[0]),
            -c.en * (a * ph.cos[1] - w * w * ph.sin[1]),
        ]
    } else {
        [c.en_w2 * ph.sin[0], c.en_w2 * ph.sin[1]]
    };
    derivatives(c, q, p, [c.s_hat[0] + e[0], c.s_hat[1] + e[1]], dq);
    (theta3_acc, modulation)
}

/// The tangent-linear oscillator (as `ReducedGear::tangent`).
#[inline(always)]
fn tangent<L: Lane>(
    c: &Coeffs<L>,
    slopes: [L; 2],
    modulation: [L; 2],
    ph: &Phases<L>,
    v: &[L],
    dv: &mut [L],
) {
    let mut p = [L::splat(0.0); 2];
    for k in 0..2 {
        p[k] = c.stiffness_ratio[k] * modulation[k] * slopes[k] * v[D13 + k]
            + c.damping[k] * v[D13_RATE + k];
    }
    let forcing = if c.angle {
        let a = c.z3_torque_gain * (p[0] + p[1]);
        [-c.en * a * ph.cos[0], -c.en * a * ph.cos[1]]
    } else {
        [L::splat(0.0); 2]
    };
    derivatives(c, v, p, forcing, dv);
}

/// The field of the system of `kind` (`M` = 25 or 47 states) at `y`, mesh phases `ph`.
#[inline(always)]
pub fn field<L: Lane, const M: usize>(
    c: &Coeffs<L>,
    kind: Kind<L>,
    y: &[L; M],
    ph: &Phases<L>,
    dy: &mut [L; M],
) {
    let theta3_rate = y[THETA3_RATE];
    let (theta3_acc, modulation) = oscillator(c, &y[..NX], theta3_rate, ph, &mut dy[..NX]);
    dy[THETA3] = theta3_rate;
    dy[THETA3_RATE] = theta3_acc;
    dy[PHI] = if c.angle { c.z3 * theta3_rate } else { c.omega };
    match kind {
        Kind::Plain => {}
        Kind::Pair => {
            let (tail, dtail) = (&y[NY..], &mut dy[NY..]);
            oscillator(c, tail, theta3_rate, ph, dtail);
        }
        Kind::Tangent(slopes) => {
            let slopes =
                slopes.unwrap_or([y[D13].dead_zone_slope(c.b), y[D23].dead_zone_slope(c.b)]);
            tangent(c, slopes, modulation, ph, &y[NY..], &mut dy[NY..]);
        }
    }
}

/// The stage derivatives k₂, k₃ and k₄ of a substep, kept by the caller from one substep to
/// the next: a substep writes every element before it reads it, so nothing is initialised per
/// substep (three zeroed arrays of 47 states in four lanes were 4.5 kB of `memset` per
/// substep, 7 % of a variational plane's computing threads on a 2 GHz Zen core).
#[derive(Debug, Clone, Copy)]
pub struct Stages<L, const M: usize> {
    k2: [L; M],
    k3: [L; M],
    k4: [L; M],
}

impl<L: Lane, const M: usize> Stages<L, M> {
    /// Zeroed stages (their values are never read before a substep writes them).
    pub fn new() -> Self {
        let zero = L::splat(0.0);
        Self {
            k2: [zero; M],
            k3: [zero; M],
            k4: [zero; M],
        }
    }
}

impl<L: Lane, const M: usize> Default for Stages<L, M> {
    fn default() -> Self {
        Self::new()
    }
}

/// The mesh phases at the state `y`.
#[inline(always)]
pub fn phases_at<L: Lane, const M: usize>(c: &Coeffs<L>, y: &[L; M]) -> Phases<L> {
    phases(c, y[PHI])
}

/// One Gill substep of size `h` from `y` into `out`: with `FRESH`, `f0 = F(y)` is
/// computed here first, else it is given. In time excitation, `rot` holds the rotations
/// for `h` (recomputed here if it was made for another step size). `unroll`: the stage sums
/// as straight-line code (`each_index!` of `solver::lanes`; for more than four lanes on a unit
/// that holds them in its registers, where it is a constant: only there the compiler spends
/// the time on the long unrolled code). `stages` holds k₂ … k₄ and `out` the stage states
/// while the substep runs.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
pub fn substep<L: Lane, const M: usize, const FRESH: bool>(
    c: &Coeffs<L>,
    kind: Kind<L>,
    rot: &mut Rotation<L>,
    y: &[L; M],
    f0: &mut [L; M],
    h: L,
    out: &mut [L; M],
    stages: &mut Stages<L, M>,
    unroll: bool,
) {
    let t = &GILL;
    let a = |v: f64| L::splat(v);
    let ph0 = phases(c, y[PHI]);
    if FRESH {
        field(c, kind, y, &ph0, f0);
    }
    if !c.angle {
        let same = (0..L::WIDTH).all(|k| rot.h.get(k).to_bits() == h.get(k).to_bits());
        if !same {
            *rot = rotation(c, h);
        }
    }
    // The mesh phases at a stage: rotations of those at the start in time excitation,
    // from the stage's phase in angle excitation (whose rate varies).
    #[inline(always)]
    fn at<L: Lane, const M: usize>(
        c: &Coeffs<L>,
        ph0: &Phases<L>,
        rot: &Rotation<L>,
        j: usize,
        s: &[L; M],
    ) -> Phases<L> {
        if c.angle {
            phases(c, s[PHI])
        } else {
            rotate(ph0, rot, j)
        }
    }
    let Stages { k2, k3, k4 } = stages;
    // The stage states go into `out`, which the last sum then overwrites.
    let stage = out;
    // The tableau's weights times h, once per substep.
    let (h10, h20, h21, h31, h32) = (
        h * a(t.a[1][0]),
        h * a(t.a[2][0]),
        h * a(t.a[2][1]),
        h * a(t.a[3][1]),
        h * a(t.a[3][2]),
    );
    // Written out: `[0, 1, 2, 3].map(..)` stays a call for eight lanes.
    // Gill's first and last weights are both 1/6: one product for the two (k₁ + k₄).
    const { assert!(GILL.b[0] == GILL.b[3]) };
    let hb = [h * a(t.b[0]), h * a(t.b[1]), h * a(t.b[2])];
    each_index!(unroll, 0..M, |i| stage[i] = y[i] + h10 * f0[i]);
    field(c, kind, stage, &at(c, &ph0, rot, 0, stage), k2);
    each_index!(unroll, 0..M, |i| stage[i] =
        y[i] + (h20 * f0[i] + h21 * k2[i]));
    field(c, kind, stage, &at(c, &ph0, rot, 0, stage), k3);
    each_index!(unroll, 0..M, |i| stage[i] =
        y[i] + (h31 * k2[i] + h32 * k3[i]));
    field(c, kind, stage, &at(c, &ph0, rot, 1, stage), k4);
    let out = stage;
    each_index!(unroll, 0..M, |i| out[i] =
        y[i] + (hb[0] * (f0[i] + k4[i]) + hb[1] * k2[i] + hb[2] * k3[i]));
}

/// Whether the step `y → y1` crosses a backlash boundary Δₖ = ±b: the sign test of the
/// stepper's location on the four switching functions Δₖ ∓ b, on the two deflections only.
#[inline(always)]
pub fn crosses<const M: usize>(b: f64, y: &[f64; M], y1: &[f64; M]) -> bool {
    let mut any = false;
    for i in [D13, D23] {
        any |= (y[i] - b) * (y1[i] - b) < 0.0;
        any |= (y[i] + b) * (y1[i] + b) < 0.0;
    }
    any
}
