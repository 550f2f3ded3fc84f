//! The reduced dimensionless equations of motion (model.md §6–7).

use super::kernel::{self, Coeffs, Kind};
use super::parameters::{Derived, Excitation, GearParameters, Loads};
use crate::solver::{OdeSystem, StepCache};

/// Oscillatory states: 9 translations X, Δ13, Δ23 and their rates (model.md §7).
pub const NX: usize = 22;
/// All states: the oscillatory ones, the gear rotation θ₃, its rate, and the mesh phase φ.
pub const NY: usize = 25;
/// Generalised coordinates: 9 translations, Δ13, Δ23.
pub const NQ: usize = 11;

/// Layout of the state vector (dimensionless time τ = ωₙ t).
pub mod state {
    /// First of the nine translations X = ζ/b_c, ordered x₁ y₁ z₁ x₂ y₂ z₂ x₃ y₃ z₃ `[-]`.
    pub const X: usize = 0;
    /// Mesh deflection Δ13 = δ13/b_c `[-]`.
    pub const D13: usize = 9;
    /// Mesh deflection Δ23 = δ23/b_c `[-]`.
    pub const D23: usize = 10;
    /// First of the rates dX/dτ `[-]`.
    pub const X_RATE: usize = 11;
    /// Δ13′ = dΔ13/dτ `[-]`.
    pub const D13_RATE: usize = 20;
    /// Δ23′ `[-]`.
    pub const D23_RATE: usize = 21;
    /// Gear rotation θ₃ `[rad]`.
    pub const THETA3: usize = 22;
    /// θ₃′ = dθ₃/dτ = θ̇₃/ωₙ `[rad]`.
    pub const THETA3_RATE: usize = 23;
    /// Mesh phase φ, kept in [0, 2π) `[rad]`.
    pub const PHI: usize = 24;
}
use state::*;

/// Backlash dead zone g(Δ) of half width `b` (model.md §4, paper eq. 17).
#[inline]
pub fn dead_zone(delta: f64, b: f64) -> f64 {
    if delta > b {
        delta - b
    } else if delta < -b {
        delta + b
    } else {
        0.0
    }
}

/// Slope of [`dead_zone`]: 1 in contact, 0 in the gap.
#[inline]
pub fn dead_zone_slope(delta: f64, b: f64) -> f64 {
    if delta.abs() > b {
        1.0
    } else {
        0.0
    }
}

/// Indices of the translations that mesh 1–3 and mesh 2–3 act on, in the order their
/// projections are summed. Mesh 2–3 is summed in the order mirrored to mesh 1–3
/// (y₂ ↔ x₁, x₂ ↔ y₁), so that on the symmetric subspace both meshes are computed with the
/// same operations and the symmetry holds to the last bit (model.md §11).
const DOT13: [usize; 6] = [0, 1, 2, 6, 7, 8];
const DOT23: [usize; 6] = [4, 3, 5, 6, 7, 8];

/// The reduced model, ready to evaluate: parameters with all coefficients precomputed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ReducedGear {
    /// Parameters it was built from.
    pub params: GearParameters,
    /// Torques it was built with.
    pub loads: Loads,
    /// Derived quantities.
    pub derived: Derived,
    /// Projection vectors u13, u23 on the translations (model.md §3).
    pub u: [[f64; 9]; 2],
    /// 2 ξ_b Ωᵢ per translation.
    pub(super) two_xi_b_omega: [f64; 9],
    /// Ωᵢ² per translation.
    pub(super) omega_sq: [f64; 9],
    /// k_m1 uⱼ/(mᵢ ωₙ²) per translation: the gain k_m1/(mᵢ ωₙ²) times each projection, so
    /// that the accelerations make one product per mesh force (the fused substep's too).
    pub(super) gain_u: [[f64; 9]; 2],
    /// ψ₁ = ψ₂: both meshes share one sine.
    pub(super) same_phase: bool,
    /// k_mₖ/k_m1.
    pub(super) stiffness_ratio: [f64; 2],
    /// cₖ ωₙ/k_m1 (= 2ξ for identical meshes).
    pub(super) damping: [f64; 2],
    /// a₃²(νₖ + ν₃).
    pub(super) direct: [f64; 2],
    /// a₃² ν₃.
    pub(super) cross: f64,
    /// ŝₖ = sₖ/(ωₙ² b_c).
    pub(super) s_hat: [f64; 2],
    /// T_L/(J₃ ωₙ²).
    pub(super) load_hat: f64,
    /// a₃ r₃ k_m1 b_c/(J₃ ωₙ²).
    pub(super) torque_gain: f64,
    /// The same coefficients in the layout of the fused substep.
    pub(super) coeffs: Coeffs<f64>,
}

/// What one evaluation of the oscillator computes besides the derivatives.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct FieldParts {
    /// θ₃″ `[-]`.
    pub theta3_acc: f64,
    /// Dimensionless mesh forces P13, P23 `[-]`.
    pub p: [f64; 2],
    /// sin(φ + ψₖ) `[-]`.
    pub sin: [f64; 2],
    /// cos(φ + ψₖ) `[-]`.
    pub cos: [f64; 2],
}

/// Instantaneous quantities at one state, in physical units where stated.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Snapshot {
    /// Dimensionless mesh forces P13, P23 `[-]`.
    pub p: [f64; 2],
    /// Mesh forces F13, F23 `[N]`.
    pub force: [f64; 2],
    /// Contact states: +1 drive side, −1 back side, 0 in the gap.
    pub contact: [i32; 2],
    /// Angular speeds θ̇₁, θ̇₂, θ̇₃ `[rad/s]`.
    pub w: [f64; 3],
    /// Translations ζ `[m]`.
    pub translations: [f64; 9],
    /// Pinion rotation angles θ₁, θ₂ `[rad]`, from the definition of δ13, δ23 (model.md §3):
    /// θₖ = (δₖ₃ − uₖ₃·ζ + eₖ)/(a₃ rₖ) + (r₃/rₖ) θ₃.
    pub theta: [f64; 2],
    /// Mesh frequency φ̇ `[rad/s]`: Ω in time excitation, z₃ θ̇₃ in angle excitation.
    pub mesh_frequency: f64,
    /// Mechanical energy `[J]` (see [`ReducedGear::energy`]).
    pub energy: f64,
}

impl ReducedGear {
    /// Builds the model for parameters `params` under torques `loads`.
    pub fn new(params: GearParameters, loads: Loads) -> Self {
        let d = Derived::new(&params);
        let [a1, a2, a3, a4, a5] = d.a;
        let u = [
            [-a2, -a3, -a1, 0.0, 0.0, 0.0, a3, -a5, a4],
            [0.0, 0.0, 0.0, a3, a2, -a1, -a3, a5, a4],
        ];
        let wn2 = d.omega_n * d.omega_n;
        let mut two_xi_b_omega = [0.0; 9];
        let mut omega_sq = [0.0; 9];
        let mut gain = [0.0; 9];
        for k in 0..9 {
            let i = k / 3;
            omega_sq[k] = params.kb[i] / (params.m[i] * wn2);
            two_xi_b_omega[k] = 2.0 * params.xi_b * omega_sq[k].sqrt();
            gain[k] = params.km[0] / (params.m[i] * wn2);
        }
        let a3sq = a3 * a3;
        let s =
            |k: usize, t: f64| a3 * d.r[k] * t / params.j[k] + a3 * d.r[2] * loads.tl / params.j[2];
        let scale = wn2 * params.bc;
        let mut g = Self {
            params,
            loads,
            derived: d,
            u,
            two_xi_b_omega,
            omega_sq,
            gain_u: u.map(|uj| std::array::from_fn(|k| gain[k] * uj[k])),
            same_phase: params.psi[0] == params.psi[1],
            stiffness_ratio: [1.0, params.km[1] / params.km[0]],
            damping: [
                d.c_mesh[0] * d.omega_n / params.km[0],
                d.c_mesh[1] * d.omega_n / params.km[0],
            ],
            direct: [a3sq * (d.nu[0] + d.nu[2]), a3sq * (d.nu[1] + d.nu[2])],
            cross: a3sq * d.nu[2],
            s_hat: [s(0, loads.t1) / scale, s(1, loads.t2) / scale],
            load_hat: loads.tl / (params.j[2] * wn2),
            torque_gain: a3 * d.r[2] * params.km[0] * params.bc / (params.j[2] * wn2),
            coeffs: Coeffs::default(),
        };
        g.coeffs = Coeffs::of(&g);
        g
    }

    /// The coefficients of the fused substep ([`super::kernel`]).
    pub fn coeffs(&self) -> &Coeffs<f64> {
        &self.coeffs
    }

    /// The state at rest (model.md §8): translations 0, deflections and their rates as
    /// given, θ₃ = 0, θ̇₃ = Ω/z₃, φ = 0.
    pub fn rest_state(&self, delta: [f64; 2], delta_rate: [f64; 2]) -> [f64; NY] {
        let mut q = [0.0; NX];
        q[D13] = delta[0];
        q[D23] = delta[1];
        q[D13_RATE] = delta_rate[0];
        q[D23_RATE] = delta_rate[1];
        self.start_state(&q)
    }

    /// The start state with the 22 oscillatory states `q` given (in the order of
    /// [`state`]) and the rotation as at rest: θ₃ = 0, θ̇₃ = Ω/z₃, φ = 0.
    pub fn start_state(&self, q: &[f64; NX]) -> [f64; NY] {
        let mut y = [0.0; NY];
        y[..NX].copy_from_slice(q);
        y[THETA3_RATE] = self.params.omega / f64::from(self.params.z3);
        y
    }

    /// ŝ13, ŝ23 `[-]`.
    pub fn s_hat(&self) -> [f64; 2] {
        self.s_hat
    }

    /// Mesh phases φ + ψₖ: their sines and cosines.
    #[inline(always)]
    pub(crate) fn phases(&self, phi: f64) -> ([f64; 2], [f64; 2]) {
        let (s1, c1) = super::trig::sin_cos(phi + self.params.psi[0]);
        if self.same_phase {
            return ([s1, s1], [c1, c1]);
        }
        let (s2, c2) = super::trig::sin_cos(phi + self.params.psi[1]);
        ([s1, s2], [c1, c2])
    }

    /// Dimensionless mesh forces Pₖ (model.md §7).
    #[inline(always)]
    fn mesh_forces(&self, delta: [f64; 2], rate: [f64; 2], sin: [f64; 2]) -> [f64; 2] {
        let b = self.params.b;
        self.mesh_forces_of([dead_zone(delta[0], b), dead_zone(delta[1], b)], rate, sin)
    }

    /// Mesh forces Pₖ for dead-zone values `g` = g(Δₖ).
    #[inline(always)]
    fn mesh_forces_of(&self, g: [f64; 2], rate: [f64; 2], sin: [f64; 2]) -> [f64; 2] {
        let p = &self.params;
        let mut out = [0.0; 2];
        for k in 0..2 {
            out[k] =
                self.stiffness_ratio[k] * (1.0 + p.mk * sin[k]) * g[k] + self.damping[k] * rate[k];
        }
        out
    }

    /// Accelerations of the 11 coordinates for mesh forces `p`, with `forcing[k]` the
    /// force-independent part of Δₖ″ (ŝₖ and the transmission-error term).
    #[inline(always)]
    pub(super) fn accelerations(&self, y: &[f64; NX], p: [f64; 2], forcing: [f64; 2]) -> [f64; NQ] {
        let mut acc = [0.0; NQ];
        // Pinion 1 carries only mesh 1-3, pinion 2 only mesh 2-3, the gear both.
        // The gain times the mesh forces' share of translation k.
        let load = |k: usize| match k {
            0..=2 => self.gain_u[0][k] * p[0],
            3..=5 => self.gain_u[1][k] * p[1],
            _ => self.gain_u[0][k] * p[0] + self.gain_u[1][k] * p[1],
        };
        for k in 0..9 {
            acc[k] =
                -self.two_xi_b_omega[k] * y[X_RATE + k] - self.omega_sq[k] * y[X + k] - load(k);
        }
        let mut dot = [0.0; 2];
        for n in 0..6 {
            dot[0] += self.u[0][DOT13[n]] * acc[DOT13[n]];
            dot[1] += self.u[1][DOT23[n]] * acc[DOT23[n]];
        }
        acc[9] = dot[0] + forcing[0] - self.direct[0] * p[0] - self.cross * p[1];
        acc[10] = dot[1] + forcing[1] - self.direct[1] * p[1] - self.cross * p[0];
        acc
    }

    /// θ₃″ for mesh forces `p`.
    #[inline(always)]
    pub(super) fn gear_acceleration(&self, p: [f64; 2]) -> f64 {
        -self.load_hat + self.torque_gain * (p[0] + p[1])
    }

    /// −ë/(ωₙ² b_c) for both meshes (model.md §6–7).
    #[inline(always)]
    fn error_forcing(
        &self,
        theta3_rate: f64,
        theta3_acc: f64,
        sin: [f64; 2],
        cos: [f64; 2],
    ) -> [f64; 2] {
        let en = self.params.en;
        match self.params.excitation {
            Excitation::Time => {
                let w2 = self.params.omega * self.params.omega;
                [en * w2 * sin[0], en * w2 * sin[1]]
            }
            Excitation::Angle => {
                let z3 = f64::from(self.params.z3);
                let (w, a) = (z3 * theta3_rate, z3 * theta3_acc);
                [
                    -en * (a * cos[0] - w * w * sin[0]),
                    -en * (a * cos[1] - w * w * sin[1]),
                ]
            }
        }
    }

    /// dφ/dτ.
    #[inline]
    pub(crate) fn phase_rate(&self, theta3_rate: f64) -> f64 {
        match self.params.excitation {
            Excitation::Time => self.params.omega,
            Excitation::Angle => f64::from(self.params.z3) * theta3_rate,
        }
    }

    /// Derivatives of the 22 oscillatory states `q` (written to `dq`) given the gear
    /// speed θ₃′ and mesh phase φ; returns θ₃″.
    #[inline(always)]
    pub(crate) fn oscillator(&self, q: &[f64], theta3_rate: f64, phi: f64, dq: &mut [f64]) -> f64 {
        self.oscillator_parts(q, theta3_rate, self.phases(phi), dq)
            .theta3_acc
    }

    /// [`ReducedGear::oscillator`] with the mesh phases' sines and cosines already computed
    /// (an augmented system evaluates them once for both of its parts).
    #[inline(always)]
    pub(crate) fn oscillator_at(
        &self,
        q: &[f64],
        theta3_rate: f64,
        phases: ([f64; 2], [f64; 2]),
        dq: &mut [f64],
    ) -> f64 {
        self.oscillator_parts(q, theta3_rate, phases, dq).theta3_acc
    }

    /// [`ReducedGear::oscillator_at`], also returning the mesh forces and phase sines and
    /// cosines it evaluated on the way (for the power terms of [`super::energy`]).
    #[inline(always)]
    pub(crate) fn oscillator_parts(
        &self,
        q: &[f64],
        theta3_rate: f64,
        (sin, cos): ([f64; 2], [f64; 2]),
        dq: &mut [f64],
    ) -> FieldParts {
        let q: [f64; NX] = std::array::from_fn(|i| q[i]);
        let p = self.mesh_forces([q[D13], q[D23]], [q[D13_RATE], q[D23_RATE]], sin);
        self.field_of(&q, p, theta3_rate, (sin, cos), dq)
    }

    /// [`ReducedGear::oscillator_at`] with each mesh's dead zone evaluated on a given side
    /// (`sides[k]`: +1 drive-side contact g = Δ − b, −1 back side g = Δ + b, 0 the gap)
    /// rather than the side Δ lies on: a field affine in b within one contact mode, for
    /// the parameter derivatives of [`super::variational`].
    #[inline]
    pub(crate) fn oscillator_on_sides(
        &self,
        q: &[f64],
        theta3_rate: f64,
        (sin, cos): ([f64; 2], [f64; 2]),
        sides: [f64; 2],
        dq: &mut [f64],
    ) {
        let q: [f64; NX] = std::array::from_fn(|i| q[i]);
        let b = self.params.b;
        let g = |k: usize| {
            let d = q[D13 + k];
            if sides[k] > 0.0 {
                d - b
            } else if sides[k] < 0.0 {
                d + b
            } else {
                0.0
            }
        };
        let p = self.mesh_forces_of([g(0), g(1)], [q[D13_RATE], q[D23_RATE]], sin);
        self.field_of(&q, p, theta3_rate, (sin, cos), dq);
    }

    /// The oscillatory derivatives for mesh forces `p`.
    #[inline(always)]
    fn field_of(
        &self,
        q: &[f64; NX],
        p: [f64; 2],
        theta3_rate: f64,
        (sin, cos): ([f64; 2], [f64; 2]),
        dq: &mut [f64],
    ) -> FieldParts {
        let theta3_acc = self.gear_acceleration(p);
        let e = self.error_forcing(theta3_rate, theta3_acc, sin, cos);
        let acc = self.accelerations(q, p, [self.s_hat[0] + e[0], self.s_hat[1] + e[1]]);
        let dq = &mut dq[..NX];
        dq[..NQ].copy_from_slice(&q[X_RATE..]);
        dq[NQ..].copy_from_slice(&acc);
        FieldParts {
            theta3_acc,
            p,
            sin,
            cos,
        }
    }

    /// Slopes g′(Δ13), g′(Δ23) of the dead zone at the oscillatory state `q`.
    #[inline]
    pub(crate) fn slopes(&self, q: &[f64]) -> [f64; 2] {
        [
            dead_zone_slope(q[D13], self.params.b),
            dead_zone_slope(q[D23], self.params.b),
        ]
    }

    /// Slopes from the sides of the four switching surfaces of
    /// [`ReducedGear::contact_switches`]: in contact when Δ − b > 0 or Δ + b < 0.
    #[inline]
    pub(crate) fn slopes_in_mode(mode: &[i8]) -> [f64; 2] {
        let contact = |k: usize| {
            if mode[2 * k] > 0 || mode[2 * k + 1] < 0 {
                1.0
            } else {
                0.0
            }
        };
        [contact(0), contact(1)]
    }

    /// Contact sides of both meshes (+1 drive side, −1 back side, 0 gap) from the sides of
    /// the four switching surfaces of [`ReducedGear::contact_switches`], or from the
    /// oscillatory state `q` when `mode` is empty.
    #[inline]
    pub(crate) fn sides(&self, q: &[f64], mode: &[i8]) -> [f64; 2] {
        let side = |k: usize| {
            let (upper, lower) = if mode.len() >= 4 {
                (mode[2 * k] > 0, mode[2 * k + 1] < 0)
            } else {
                let d = q[D13 + k];
                (d > self.params.b, d < -self.params.b)
            };
            if upper {
                1.0
            } else if lower {
                -1.0
            } else {
                0.0
            }
        };
        [side(0), side(1)]
    }

    /// Tangent-linear derivatives: `dv = J v` for the oscillatory states, at the mesh
    /// phases' sines and cosines `(sin, cos)` (see [`ReducedGear::phases`]) with dead-zone
    /// slopes `slopes` (those of the reference trajectory).
    #[inline]
    pub(crate) fn tangent(
        &self,
        slopes: [f64; 2],
        (sin, cos): ([f64; 2], [f64; 2]),
        v: &[f64],
        dv: &mut [f64],
    ) {
        let pr = &self.params;
        let mut p = [0.0; 2];
        for k in 0..2 {
            p[k] = self.stiffness_ratio[k] * (1.0 + pr.mk * sin[k]) * slopes[k] * v[D13 + k]
                + self.damping[k] * v[D13_RATE + k];
        }
        let forcing = match pr.excitation {
            Excitation::Time => [0.0, 0.0],
            Excitation::Angle => {
                let a = f64::from(pr.z3) * self.torque_gain * (p[0] + p[1]);
                [-pr.en * a * cos[0], -pr.en * a * cos[1]]
            }
        };
        let v: [f64; NX] = std::array::from_fn(|i| v[i]);
        let acc = self.accelerations(&v, p, forcing);
        let dv = &mut dv[..NX];
        dv[..NQ].copy_from_slice(&v[X_RATE..]);
        dv[NQ..].copy_from_slice(&acc);
    }

    /// Forces, contact states, speeds, angles, translations, mesh frequency and mechanical
    /// energy at state `y`.
    pub fn snapshot(&self, y: &[f64; NY]) -> Snapshot {
        let p = &self.params;
        let d = &self.derived;
        let (sin, cos) = self.phases(y[PHI]);
        let pk = self.mesh_forces([y[D13], y[D23]], [y[D13_RATE], y[D23_RATE]], sin);
        let contact = |delta: f64| {
            if delta > p.b {
                1
            } else if delta < -p.b {
                -1
            } else {
                0
            }
        };
        let wn = d.omega_n;
        let w3 = wn * y[THETA3_RATE];
        let phase_rate = self.phase_rate(y[THETA3_RATE]);
        let mut w = [0.0; 3];
        for k in 0..2 {
            let u_dot: f64 = (0..9).map(|i| self.u[k][i] * y[X_RATE + i]).sum();
            let e_rate = p.en * phase_rate * cos[k];
            w[k] = p.bc * wn * (y[D13_RATE + k] - u_dot + e_rate) / (d.a[2] * d.r[k])
                + d.r[2] / d.r[k] * w3;
        }
        w[2] = w3;
        let mut translations = [0.0; 9];
        for i in 0..9 {
            translations[i] = y[X + i] * p.bc;
        }
        let mut theta = [0.0; 2];
        for k in 0..2 {
            let u_dot: f64 = (0..9).map(|i| self.u[k][i] * y[X + i]).sum();
            let e = p.en * sin[k];
            theta[k] =
                p.bc * (y[D13 + k] - u_dot + e) / (d.a[2] * d.r[k]) + d.r[2] / d.r[k] * y[THETA3];
        }
        Snapshot {
            p: pk,
            force: [pk[0] * p.km[0] * p.bc, pk[1] * p.km[0] * p.bc],
            contact: [contact(y[D13]), contact(y[D23])],
            w,
            translations,
            theta,
            mesh_frequency: wn * phase_rate,
            energy: self.energy_at(y, &w, sin),
        }
    }

    /// Keeps the mesh phase in [0, 2π): φ enters only through sin and cos.
    #[inline]
    pub fn wrap_phase(y: &mut [f64]) {
        if !(0.0..std::f64::consts::TAU).contains(&y[PHI]) {
            y[PHI] = super::trig::wrap_tau(y[PHI]);
        }
    }

    /// The four switching functions Δₖ ∓ b and their rates.
    #[inline]
    pub(crate) fn contact_switches(
        &self,
        y: &[f64],
        f: &[f64],
        value: &mut [f64],
        rate: &mut [f64],
    ) {
        let b = self.params.b;
        for k in 0..2 {
            value[2 * k] = y[D13 + k] - b;
            value[2 * k + 1] = y[D13 + k] + b;
            rate[2 * k] = f[D13 + k];
            rate[2 * k + 1] = f[D13 + k];
        }
    }
}

impl OdeSystem<NY> for ReducedGear {
    #[inline]
    fn rhs(&self, y: &[f64; NY], dy: &mut [f64; NY]) {
        let theta3_acc = self.oscillator(&y[..NX], y[THETA3_RATE], y[PHI], &mut dy[..NX]);
        dy[THETA3] = y[THETA3_RATE];
        dy[THETA3_RATE] = theta3_acc;
        dy[PHI] = self.phase_rate(y[THETA3_RATE]);
    }

    #[inline]
    fn substep(
        &self,
        y: &[f64; NY],
        f0: &mut [f64; NY],
        h: f64,
        out: &mut [f64; NY],
        _mode: &[i8],
        cache: &mut StepCache,
    ) {
        crate::simd::substep(
            crate::simd::Unit::best(),
            &self.coeffs,
            Kind::Plain,
            cache,
            y,
            f0,
            true,
            h,
            out,
        );
    }

    #[inline]
    fn step_from(
        &self,
        y: &[f64; NY],
        f0: &[f64; NY],
        h: f64,
        out: &mut [f64; NY],
        _mode: &[i8],
        cache: &mut StepCache,
    ) {
        let mut f = *f0;
        crate::simd::substep(
            crate::simd::Unit::best(),
            &self.coeffs,
            Kind::Plain,
            cache,
            y,
            &mut f,
            false,
            h,
            out,
        );
    }

    fn switch_count(&self) -> usize {
        4
    }

    fn switches(&self, y: &[f64; NY], f: &[f64; NY], value: &mut [f64], rate: &mut [f64]) {
        self.contact_switches(y, f, value, rate);
    }

    #[inline]
    fn crosses(&self, y: &[f64; NY], y1: &[f64; NY]) -> Option<bool> {
        Some(kernel::crosses(self.params.b, y, y1))
    }
}
