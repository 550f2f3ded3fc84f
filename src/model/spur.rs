//! The single-degree-of-freedom spur gear pair with backlash of Kahraman and Singh
//! (J. Sound Vib. 142 (1990) 49–75), the validation model of the harness:
//!
//! x″ + 2ζx′ + (1 + α cos φ) f(x) = F_m + F_a Ω² cos φ,   φ′ = Ω,
//!
//! with the dead zone f of half width 1 (lengths in units of the half backlash, time in
//! units of the inverse natural frequency). State `[x, x′, φ]`.

use super::dynamics::{dead_zone, dead_zone_slope};
use crate::solver::OdeSystem;

/// States: x, x′, φ.
pub const SPUR_N: usize = 3;
/// States with a perturbation of (x, x′).
pub const SPUR_NA: usize = 5;

/// Parameters of the spur gear pair (all dimensionless).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SpurGearPair {
    /// Damping ratio ζ `[-]`.
    pub zeta: f64,
    /// Mean force F_m `[-]`.
    pub fm: f64,
    /// Amplitude of the transmission-error excitation F_a `[-]`.
    pub fa: f64,
    /// Mesh stiffness variation α `[-]`.
    pub alpha: f64,
    /// Mesh frequency Ω `[-]`.
    pub omega: f64,
}

// The defaults are the start values of the variable table: see `crate::spur`.

/// cos φ by the crate's own polynomial, not the C library's `cos`: the library differs
/// between platforms in the last bits (glibc on Linux, msvcrt on Windows), and so would the
/// trajectory; this gives the same bits on every platform.
#[inline]
fn cos(phi: f64) -> f64 {
    super::trig::sin_cos(phi).1
}

impl SpurGearPair {
    /// Acceleration for given stiffness slope handling.
    #[inline]
    fn stiffness(&self, phi: f64) -> f64 {
        1.0 + self.alpha * cos(phi)
    }

    /// x″ at (x, x′, φ).
    #[inline]
    pub fn acceleration(&self, x: f64, v: f64, phi: f64) -> f64 {
        let c = cos(phi);
        self.fm + self.fa * self.omega * self.omega * c
            - 2.0 * self.zeta * v
            - (1.0 + self.alpha * c) * dead_zone(x, 1.0)
    }

    /// The no-impact steady amplitude A = F_a Ω²/√((1 − Ω²)² + (2ζΩ)²) of the linear
    /// response about the static deflection (α = 0).
    pub fn no_impact_amplitude(&self) -> f64 {
        let w2 = self.omega * self.omega;
        self.fa * w2 / ((1.0 - w2).powi(2) + (2.0 * self.zeta * self.omega).powi(2)).sqrt()
    }

    /// Tangent-linear derivatives (v₀′, v₁′) of a tangent vector `v` of (x, x′) at mesh
    /// phase `phi` with dead-zone slope `slope`.
    #[inline]
    pub(crate) fn tangent(&self, slope: f64, phi: f64, v: [f64; 2]) -> (f64, f64) {
        (
            v[1],
            -2.0 * self.zeta * v[1] - self.stiffness(phi) * slope * v[0],
        )
    }

    /// ∂x″/∂φ at (x, φ).
    #[inline]
    pub(crate) fn phase_derivative(&self, x: f64, phi: f64) -> f64 {
        -phi.sin() * (self.fa * self.omega * self.omega - self.alpha * dead_zone(x, 1.0))
    }

    /// The dead zone's slope from the sides of the two switching surfaces (in contact when
    /// x − 1 > 0 or x + 1 < 0), or from `x` when `mode` is empty.
    #[inline]
    pub(crate) fn slope_in(x: f64, mode: &[i8]) -> f64 {
        if mode.len() < 2 {
            return dead_zone_slope(x, 1.0);
        }
        if mode[0] > 0 || mode[1] < 0 {
            1.0
        } else {
            0.0
        }
    }

    pub(crate) fn switches_of(y: &[f64], f: &[f64], value: &mut [f64], rate: &mut [f64]) {
        value[0] = y[0] - 1.0;
        value[1] = y[0] + 1.0;
        rate[0] = f[0];
        rate[1] = f[0];
    }
}

impl OdeSystem<SPUR_N> for SpurGearPair {
    #[inline]
    fn rhs(&self, y: &[f64; SPUR_N], dy: &mut [f64; SPUR_N]) {
        dy[0] = y[1];
        dy[1] = self.acceleration(y[0], y[1], y[2]);
        dy[2] = self.omega;
    }

    fn switch_count(&self) -> usize {
        2
    }

    fn switches(&self, y: &[f64; SPUR_N], f: &[f64; SPUR_N], value: &mut [f64], rate: &mut [f64]) {
        Self::switches_of(y, f, value, rate);
    }
}

/// Reference and a second trajectory's (x, x′).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SpurPair<'a>(pub &'a SpurGearPair);

/// Reference and a tangent vector of (x, x′).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SpurTangent<'a>(pub &'a SpurGearPair);

impl OdeSystem<SPUR_NA> for SpurPair<'_> {
    fn rhs(&self, y: &[f64; SPUR_NA], dy: &mut [f64; SPUR_NA]) {
        let m = self.0;
        dy[0] = y[1];
        dy[1] = m.acceleration(y[0], y[1], y[2]);
        dy[2] = m.omega;
        dy[3] = y[4];
        dy[4] = m.acceleration(y[3], y[4], y[2]);
    }

    fn switch_count(&self) -> usize {
        2
    }

    fn switches(
        &self,
        y: &[f64; SPUR_NA],
        f: &[f64; SPUR_NA],
        value: &mut [f64],
        rate: &mut [f64],
    ) {
        SpurGearPair::switches_of(y, f, value, rate);
    }
}

impl SpurTangent<'_> {
    fn eval(&self, y: &[f64; SPUR_NA], dy: &mut [f64; SPUR_NA], slope: f64) {
        let m = self.0;
        dy[0] = y[1];
        dy[1] = m.acceleration(y[0], y[1], y[2]);
        dy[2] = m.omega;
        (dy[3], dy[4]) = m.tangent(slope, y[2], [y[3], y[4]]);
    }
}

impl OdeSystem<SPUR_NA> for SpurTangent<'_> {
    fn rhs(&self, y: &[f64; SPUR_NA], dy: &mut [f64; SPUR_NA]) {
        self.eval(y, dy, dead_zone_slope(y[0], 1.0));
    }

    /// In contact when x − 1 > 0 or x + 1 < 0, as the stepper's piece says (see
    /// [`OdeSystem::rhs_in_mode`]).
    fn rhs_in_mode(&self, y: &[f64; SPUR_NA], dy: &mut [f64; SPUR_NA], mode: &[i8]) {
        self.eval(y, dy, SpurGearPair::slope_in(y[0], mode));
    }

    fn switch_count(&self) -> usize {
        2
    }

    fn switches(
        &self,
        y: &[f64; SPUR_NA],
        f: &[f64; SPUR_NA],
        value: &mut [f64],
        rate: &mut [f64],
    ) {
        SpurGearPair::switches_of(y, f, value, rate);
    }
}
