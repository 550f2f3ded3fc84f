//! The variational equations of all oscillatory directions at once, with the sensitivity
//! to one parameter (model.md §16): the reference trajectory, the fundamental matrix Φ of
//! its oscillatory states and ∂x/∂p, integrated together.
//!
//! Φ′ = J Φ column by column with the piecewise-constant Jacobian J of the contact mode
//! (the tangent field of [`super::tangent`], one column per direction), Φ(0) = I; at a
//! located crossing nothing jumps: the dead zone is continuous, so the vector field is
//! too, and the saltation matrix I + (f⁺ − f⁻) nᵀ/(nᵀ f⁻) is the identity. The parameter
//! derivative s = ∂x/∂p obeys s′ = J s + ∂f/∂p + (∂f/∂φ) ∂φ/∂p with (∂φ/∂p)′ = ∂φ′/∂p, s(0) = 0;
//! ∂f/∂p is a central difference of the field between the models at p ± ε evaluated on the
//! reference's contact sides, exact (to rounding) for a field affine or quadratic in p.
//!
//! Time excitation only: in angle excitation the oscillatory states couple to the gear
//! rotation, which is not among them (the slaves refuse it).

use super::dynamics::{state::*, ReducedGear, NX, NY};
use super::kernel;
use super::spur::{SpurGearPair, SPUR_N};
use super::tangent::reference;
use crate::solver::OdeSystem;
use crate::variational::{block_len, Sensitivity};

/// States of CombiningGear's variational system: the reference, Φ (22 × 22), ∂x/∂p, ∂φ/∂p.
pub const GEAR_NV: usize = NY + block_len(NX);
/// Oscillatory states of SpurGearPair: x, x′.
pub const SPUR_P: usize = 2;
/// States of SpurGearPair's variational system.
pub const SPUR_NV: usize = SPUR_N + block_len(SPUR_P);

/// CombiningGear's reference with its fundamental matrix and parameter derivative.
#[derive(Debug, Clone, Copy)]
pub struct GearVariational<'a> {
    /// The model of the reference.
    pub gear: &'a ReducedGear,
    /// The models at p ± ε, when a parameter derivative is asked for.
    pub sensitivity: Option<&'a Sensitivity<ReducedGear>>,
}

impl GearVariational<'_> {
    fn eval(&self, y: &[f64; GEAR_NV], dy: &mut [f64; GEAR_NV], mode: &[i8]) {
        let gear = self.gear;
        let (head, tail) = y.split_at(NY);
        let (dhead, dtail) = dy.split_at_mut(NY);
        let (theta3_rate, phases) = reference(gear, head, dhead);
        let slopes = if mode.len() >= 4 {
            ReducedGear::slopes_in_mode(mode)
        } else {
            gear.slopes(head)
        };
        let (columns, rest) = tail.split_at(NX * NX);
        let (dcolumns, drest) = dtail.split_at_mut(NX * NX);
        for (v, dv) in columns.chunks_exact(NX).zip(dcolumns.chunks_exact_mut(NX)) {
            gear.tangent(slopes, phases, v, dv);
        }
        let Some(sens) = self.sensitivity else {
            drest.fill(0.0);
            return;
        };
        let q = &head[..NX];
        let (s, s_phi) = (&rest[..NX], rest[NX]);
        let ds = &mut drest[..NX];
        gear.tangent(slopes, phases, s, ds);
        let sides = gear.sides(q, mode);
        let (mut fp, mut fm) = ([0.0; NX], [0.0; NX]);
        let phi = head[PHI];
        sens.plus
            .oscillator_on_sides(q, theta3_rate, sens.plus.phases(phi), sides, &mut fp);
        sens.minus
            .oscillator_on_sides(q, theta3_rate, sens.minus.phases(phi), sides, &mut fm);
        for i in 0..NX {
            ds[i] += (fp[i] - fm[i]) / sens.width;
        }
        if s_phi != 0.0 {
            // In time excitation the field is affine in the mesh phases' sines, so the
            // difference with the sines moved by their derivative is exactly ∂f/∂φ.
            let (sin, cos) = phases;
            let turned = (
                [sin[0] + cos[0], sin[1] + cos[1]],
                [cos[0] - sin[0], cos[1] - sin[1]],
            );
            let (mut f0, mut f1) = ([0.0; NX], [0.0; NX]);
            gear.oscillator_on_sides(q, theta3_rate, phases, sides, &mut f0);
            gear.oscillator_on_sides(q, theta3_rate, turned, sides, &mut f1);
            for i in 0..NX {
                ds[i] += s_phi * (f1[i] - f0[i]);
            }
        }
        drest[NX] =
            (sens.plus.phase_rate(theta3_rate) - sens.minus.phase_rate(theta3_rate)) / sens.width;
    }
}

impl OdeSystem<GEAR_NV> for GearVariational<'_> {
    fn rhs(&self, y: &[f64; GEAR_NV], dy: &mut [f64; GEAR_NV]) {
        self.eval(y, dy, &[]);
    }

    /// The Jacobian and the contact sides of ∂f/∂p follow the piece's mode.
    fn rhs_in_mode(&self, y: &[f64; GEAR_NV], dy: &mut [f64; GEAR_NV], mode: &[i8]) {
        self.eval(y, dy, mode);
    }

    fn switch_count(&self) -> usize {
        4
    }

    fn switches(
        &self,
        y: &[f64; GEAR_NV],
        f: &[f64; GEAR_NV],
        value: &mut [f64],
        rate: &mut [f64],
    ) {
        self.gear.contact_switches(y, f, value, rate);
    }

    #[inline]
    fn crosses(&self, y: &[f64; GEAR_NV], y1: &[f64; GEAR_NV]) -> Option<bool> {
        Some(kernel::crosses(self.gear.params.b, y, y1))
    }
}

/// SpurGearPair's reference with its fundamental matrix (2 × 2) and parameter derivative.
#[derive(Debug, Clone, Copy)]
pub struct SpurVariational<'a> {
    /// The model of the reference.
    pub model: &'a SpurGearPair,
    /// The models at p ± ε, when a parameter derivative is asked for.
    pub sensitivity: Option<&'a Sensitivity<SpurGearPair>>,
}

impl SpurVariational<'_> {
    fn eval(&self, y: &[f64; SPUR_NV], dy: &mut [f64; SPUR_NV], mode: &[i8]) {
        let m = self.model;
        let (x, v, phi) = (y[0], y[1], y[2]);
        dy[0] = v;
        dy[1] = m.acceleration(x, v, phi);
        dy[2] = m.omega;
        let slope = SpurGearPair::slope_in(x, mode);
        let n = SPUR_N;
        for j in 0..SPUR_P {
            let c = n + j * SPUR_P;
            let (dv0, dv1) = m.tangent(slope, phi, [y[c], y[c + 1]]);
            dy[c] = dv0;
            dy[c + 1] = dv1;
        }
        let s = n + SPUR_P * SPUR_P;
        let Some(sens) = self.sensitivity else {
            dy[s..].fill(0.0);
            return;
        };
        let (ds0, mut ds1) = m.tangent(slope, phi, [y[s], y[s + 1]]);
        ds1 += (sens.plus.acceleration(x, v, phi) - sens.minus.acceleration(x, v, phi))
            / sens.width
            + y[s + 2] * m.phase_derivative(x, phi);
        dy[s] = ds0;
        dy[s + 1] = ds1;
        dy[s + 2] = (sens.plus.omega - sens.minus.omega) / sens.width;
    }
}

impl OdeSystem<SPUR_NV> for SpurVariational<'_> {
    fn rhs(&self, y: &[f64; SPUR_NV], dy: &mut [f64; SPUR_NV]) {
        self.eval(y, dy, &[]);
    }

    fn rhs_in_mode(&self, y: &[f64; SPUR_NV], dy: &mut [f64; SPUR_NV], mode: &[i8]) {
        self.eval(y, dy, mode);
    }

    fn switch_count(&self) -> usize {
        2
    }

    fn switches(
        &self,
        y: &[f64; SPUR_NV],
        f: &[f64; SPUR_NV],
        value: &mut [f64],
        rate: &mut [f64],
    ) {
        SpurGearPair::switches_of(y, f, value, rate);
    }
}
