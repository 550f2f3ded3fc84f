//! The model augmented with a second trajectory or a tangent vector, for the largest
//! Lyapunov exponent (model.md §11, paper eqs. 23–28).
//!
//! Both carry 22 extra states (the oscillatory ones: translations, deflections and their
//! rates). The gear rotation and mesh phase are taken from the reference trajectory: in
//! time excitation they do not depend on the oscillatory states at all, so this is exact;
//! in angle excitation it restricts the exponent to the oscillatory subspace along the
//! reference rotation.

pub use super::dynamics::NQ;
use super::dynamics::{state::*, ReducedGear, NX, NY};
use super::kernel::{self, Kind};
use crate::solver::{OdeSystem, StepCache};

/// States of an augmented system: the model's plus 22 perturbation states.
pub const NA: usize = NY + NX;

/// Reference (`0..NY`) and a second trajectory's oscillatory states (`NY..NA`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PairSystem<'a>(pub &'a ReducedGear);

/// Reference (`0..NY`) and a tangent vector of the oscillatory states (`NY..NA`),
/// evolving by the variational equation, exact for this piecewise-linear field.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TangentSystem<'a>(pub &'a ReducedGear);

/// Sines and cosines of the two mesh phases.
type Phases = ([f64; 2], [f64; 2]);

/// The reference part of an augmented system; returns θ₃′ and the mesh phases' sines and
/// cosines for the perturbation (computed once for both parts).
#[inline]
pub(super) fn reference(gear: &ReducedGear, head: &[f64], dhead: &mut [f64]) -> (f64, Phases) {
    let theta3_rate = head[THETA3_RATE];
    let phases = gear.phases(head[PHI]);
    let theta3_acc = gear.oscillator_at(&head[..NX], theta3_rate, phases, &mut dhead[..NX]);
    dhead[THETA3] = theta3_rate;
    dhead[THETA3_RATE] = theta3_acc;
    dhead[PHI] = gear.phase_rate(theta3_rate);
    (theta3_rate, phases)
}

impl OdeSystem<NA> for PairSystem<'_> {
    #[inline]
    fn rhs(&self, y: &[f64; NA], dy: &mut [f64; NA]) {
        let (head, tail) = y.split_at(NY);
        let (dhead, dtail) = dy.split_at_mut(NY);
        let (theta3_rate, phases) = reference(self.0, head, dhead);
        self.0.oscillator_at(tail, theta3_rate, phases, dtail);
    }

    #[inline]
    fn substep(
        &self,
        y: &[f64; NA],
        f0: &mut [f64; NA],
        h: f64,
        out: &mut [f64; NA],
        _mode: &[i8],
        cache: &mut StepCache,
    ) {
        crate::simd::substep(
            crate::simd::Unit::best(),
            self.0.coeffs(),
            Kind::Pair,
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
        y: &[f64; NA],
        f0: &[f64; NA],
        h: f64,
        out: &mut [f64; NA],
        _mode: &[i8],
        cache: &mut StepCache,
    ) {
        let mut f = *f0;
        crate::simd::substep(
            crate::simd::Unit::best(),
            self.0.coeffs(),
            Kind::Pair,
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

    fn switches(&self, y: &[f64; NA], f: &[f64; NA], value: &mut [f64], rate: &mut [f64]) {
        self.0.contact_switches(y, f, value, rate);
    }

    #[inline]
    fn crosses(&self, y: &[f64; NA], y1: &[f64; NA]) -> Option<bool> {
        Some(kernel::crosses(self.0.params.b, y, y1))
    }
}

impl OdeSystem<NA> for TangentSystem<'_> {
    #[inline]
    fn rhs(&self, y: &[f64; NA], dy: &mut [f64; NA]) {
        let (head, tail) = y.split_at(NY);
        let (dhead, dtail) = dy.split_at_mut(NY);
        let (_, phases) = reference(self.0, head, dhead);
        self.0.tangent(self.0.slopes(head), phases, tail, dtail);
    }

    /// The Jacobian's dead-zone slopes follow the sides the stepper gives: within a
    /// located piece the contact state is constant, and a stage evaluated exactly on a
    /// backlash boundary takes the piece's side, not one chosen by rounding.
    #[inline]
    fn rhs_in_mode(&self, y: &[f64; NA], dy: &mut [f64; NA], mode: &[i8]) {
        if mode.len() < 4 {
            return self.rhs(y, dy);
        }
        let (head, tail) = y.split_at(NY);
        let (dhead, dtail) = dy.split_at_mut(NY);
        let (_, phases) = reference(self.0, head, dhead);
        self.0
            .tangent(ReducedGear::slopes_in_mode(mode), phases, tail, dtail);
    }

    #[inline]
    fn substep(
        &self,
        y: &[f64; NA],
        f0: &mut [f64; NA],
        h: f64,
        out: &mut [f64; NA],
        mode: &[i8],
        cache: &mut StepCache,
    ) {
        let slopes = (mode.len() >= 4).then(|| ReducedGear::slopes_in_mode(mode));
        crate::simd::substep(
            crate::simd::Unit::best(),
            self.0.coeffs(),
            Kind::Tangent(slopes),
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
        y: &[f64; NA],
        f0: &[f64; NA],
        h: f64,
        out: &mut [f64; NA],
        mode: &[i8],
        cache: &mut StepCache,
    ) {
        let mut f = *f0;
        let slopes = (mode.len() >= 4).then(|| ReducedGear::slopes_in_mode(mode));
        crate::simd::substep(
            crate::simd::Unit::best(),
            self.0.coeffs(),
            Kind::Tangent(slopes),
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

    fn switches(&self, y: &[f64; NA], f: &[f64; NA], value: &mut [f64], rate: &mut [f64]) {
        self.0.contact_switches(y, f, value, rate);
    }

    #[inline]
    fn crosses(&self, y: &[f64; NA], y1: &[f64; NA]) -> Option<bool> {
        Some(kernel::crosses(self.0.params.b, y, y1))
    }
}
