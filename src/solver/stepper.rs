//! Fixed and varying (step-doubling) Gill stepping over a span, with optional location
//! of switching-surface crossings inside a step.

use super::{all_finite, gill_step_in_mode, OdeSystem, StepCache, MAX_SWITCHES};

/// Most fixed substeps one call to [`Integrator::advance`] takes (beyond, the span is refused).
pub const MAX_SUBSTEPS: f64 = 9.0e15;

/// How the integrator advances a span.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SolverSettings {
    /// Largest fixed substep `[time units of the system]`: a span is cut into
    /// `ceil(span / h_max)` equal substeps.
    pub h_max: f64,
    /// Use the varying-step (step-doubling) variant instead of fixed substeps.
    pub adaptive: bool,
    /// Local error tolerance of the varying-step variant (mixed absolute/relative) `[-]`.
    pub tolerance: f64,
    /// Largest step the varying-step variant may take.
    pub h_max_adaptive: f64,
    /// Locate the zero crossings of the system's switching functions inside each step and
    /// restart the step there.
    pub locate: bool,
    /// Most vector-field evaluations one call to [`Integrator::advance`] may make in the
    /// varying-step variant, whose number of steps is not known beforehand (a stiff system
    /// at a tight tolerance can need steps far below `h_max_adaptive`); beyond it the call
    /// fails with [`SolverError::TooMuchWork`]. 0: no limit. (Fixed substeps are counted
    /// before the first one: [`MAX_SUBSTEPS`].)
    pub max_evaluations: u64,
}

/// Counters of the work done. They wrap around instead of overflowing: they are
/// diagnostics, and a restored FMU state may hold any value (a forged one near `u64::MAX` made
/// a build with overflow checks panic; found by the cargo-fuzz target `deserialize`).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Stats {
    /// Vector-field evaluations.
    pub rhs_evaluations: u64,
    /// Accepted steps (a located crossing splits a step into two accepted pieces).
    pub accepted_steps: u64,
    /// Rejected steps of the varying-step variant.
    pub rejected_steps: u64,
    /// Located switching-surface crossings.
    pub located_crossings: u64,
}

/// Why a span could not be integrated.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum SolverError {
    /// The varying-step variant needed a step below its floor.
    #[error("step size underflow: h = {h:e} needed at {at:e} into the span")]
    StepSizeUnderflow { h: f64, at: f64 },
    /// The state or its error estimate became NaN or infinite.
    #[error("non-finite state {at:e} into the span")]
    NonFinite { at: f64 },
    /// The span was not a positive finite number, or needs more than [`MAX_SUBSTEPS`].
    #[error("span must be positive, finite and at most {MAX_SUBSTEPS:e} substeps, got {span}")]
    BadSpan { span: f64 },
    /// The varying-step variant used up [`SolverSettings::max_evaluations`].
    #[error("more than {evaluations} vector-field evaluations needed (stopped {at:e} into the span of {span:e}): the steps the tolerance requires are too small for this span; use shorter communication steps, a looser tolerance or fixed substeps")]
    TooMuchWork {
        evaluations: u64,
        at: f64,
        span: f64,
    },
}

/// The stepper's own state: the step the varying-step variant proposes next, and counters.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Integrator {
    /// Step the varying-step variant will try next (0 = not yet chosen).
    pub h_next: f64,
    /// Work counters.
    pub stats: Stats,
}

impl Default for Integrator {
    fn default() -> Self {
        Self::new()
    }
}

/// Cubic Hermite interpolant of a scalar on a step of length `h`, at fraction `theta`.
#[cfg(test)]
fn hermite(theta: f64, h: f64, s0: f64, r0: f64, s1: f64, r1: f64) -> f64 {
    let t2 = theta * theta;
    let t3 = t2 * theta;
    (2.0 * t3 - 3.0 * t2 + 1.0) * s0
        + (t3 - 2.0 * t2 + theta) * h * r0
        + (-2.0 * t3 + 3.0 * t2) * s1
        + (t3 - t2) * h * r1
}

/// Root of the Hermite interpolant in (0, 1), bracketed by `s0` and `s1` of opposite
/// signs: Newton's method on the cubic from the secant's point, kept inside the bracket
/// (a step leaving it bisects instead), to a step below 10⁻¹⁵ of the substep. Three or four
/// iterations where the Illinois variant of regula falsi took about twenty.
fn hermite_root(h: f64, s0: f64, r0: f64, s1: f64, r1: f64) -> f64 {
    // The interpolant in powers of θ: s0 + c1 θ + c2 θ² + c3 θ³.
    let (hr0, hr1) = (h * r0, h * r1);
    let c1 = hr0;
    let c2 = 3.0 * (s1 - s0) - 2.0 * hr0 - hr1;
    let c3 = 2.0 * (s0 - s1) + hr0 + hr1;
    let (mut lo, mut hi) = (0.0_f64, 1.0_f64);
    let below = s0 < 0.0;
    let mut x = s0 / (s0 - s1);
    if !(x > lo && x < hi) {
        x = 0.5;
    }
    for _ in 0..60 {
        let fx = s0 + x * (c1 + x * (c2 + x * c3));
        if fx == 0.0 {
            return x;
        }
        if (fx < 0.0) == below {
            lo = x;
        } else {
            hi = x;
        }
        let slope = c1 + x * (2.0 * c2 + x * (3.0 * c3));
        let mut next = x - fx / slope;
        if !(next > lo && next < hi) {
            next = 0.5 * (lo + hi);
        }
        if (next - x).abs() < 1e-15 || hi - lo < 1e-15 {
            return next;
        }
        x = next;
    }
    0.5 * (lo + hi)
}

/// Adds `n` to a work counter, wrapping (see [`Stats`]).
#[inline]
fn bump(counter: &mut u64, n: u64) {
    *counter = counter.wrapping_add(n);
}

impl Integrator {
    /// A fresh integrator.
    pub const fn new() -> Self {
        Self {
            h_next: 0.0,
            stats: Stats {
                rhs_evaluations: 0,
                accepted_steps: 0,
                rejected_steps: 0,
                located_crossings: 0,
            },
        }
    }

    /// Advances `y` over `span`, calling `observe(y, h)` after every accepted piece of
    /// length `h` (the observer may modify `y`, e.g. to wrap an angle or renormalise a
    /// perturbation). Fixed substeps land exactly on the end of the span.
    pub fn advance<const N: usize, S, O>(
        &mut self,
        sys: &S,
        y: &mut [f64; N],
        span: f64,
        settings: &SolverSettings,
        mut observe: O,
    ) -> Result<(), SolverError>
    where
        S: OdeSystem<N> + ?Sized,
        O: FnMut(&mut [f64; N], f64),
    {
        if !(span.is_finite() && span > 0.0) {
            return Err(SolverError::BadSpan { span });
        }
        if settings.adaptive {
            return self.advance_adaptive(sys, y, span, settings, &mut observe);
        }
        // Equal substeps of at most h_max; the 1e-12 slack keeps a span that is an exact
        // multiple of h_max from gaining a spurious extra substep through rounding.
        let count = ((span / settings.h_max) * (1.0 - 1e-12)).ceil().max(1.0);
        if count.is_nan() || count > MAX_SUBSTEPS {
            return Err(SolverError::BadSpan { span });
        }
        let n = count as u64;
        let h = span / n as f64;
        let locate = settings.locate && sys.switch_count() > 0;
        let mut mode = Mode::default();
        let mut f0 = [0.0; N];
        let mut y1 = [0.0; N];
        let mut cache = StepCache::none();
        if locate {
            // The sides at the start; from then on they change only at located crossings.
            mode = Mode::at_start(sys, y, h);
        }
        for k in 0..n {
            sys.substep(y, &mut f0, h, &mut y1, mode.as_slice(), &mut cache);
            bump(&mut self.stats.rhs_evaluations, 4);
            if locate {
                self.finish_with_location(
                    sys,
                    y,
                    &mut f0,
                    &mut y1,
                    h,
                    settings,
                    &mut mode,
                    &mut observe,
                )?;
            } else {
                *y = y1;
                bump(&mut self.stats.accepted_steps, 1);
                observe(y, h);
            }
            // A diverged state stays diverged: stop instead of stepping NaNs to the end.
            if k % 64 == 63 && !y.iter().all(|v| v.is_finite()) {
                return Err(SolverError::NonFinite {
                    at: (k + 1) as f64 * h,
                });
            }
        }
        Ok(())
    }

    /// Given the step `y → y1` of length `h` taken in `mode` (with `f0 = F(y)`), accepts
    /// it, or cuts it at the earliest switching-surface crossing and integrates the rest
    /// from there, on the far side of the surface.
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn finish_with_location<const N: usize, S, O>(
        &mut self,
        sys: &S,
        y: &mut [f64; N],
        f0: &mut [f64; N],
        y1: &mut [f64; N],
        h: f64,
        settings: &SolverSettings,
        mode: &mut Mode,
        observe: &mut O,
    ) -> Result<(), SolverError>
    where
        S: OdeSystem<N> + ?Sized,
        O: FnMut(&mut [f64; N], f64),
    {
        if sys.crosses(y, y1) == Some(false) {
            // What the first pass below finds without a crossing, told by the states alone.
            *y = *y1;
            bump(&mut self.stats.accepted_steps, 1);
            observe(y, h);
            return if all_finite(y) {
                Ok(())
            } else {
                Err(SolverError::NonFinite { at: h })
            };
        }
        let m = sys.switch_count().min(MAX_SWITCHES);
        let mut rest = h;
        // Surfaces just crossed: their sign at the start of the next piece is rounding.
        let mut skip: u16 = 0;
        let skipped = |skip: u16, j: usize| skip & (1 << j) != 0;
        let mut f1 = [0.0; N];
        let (mut s0, mut r0, mut s1, mut r1) = (
            [0.0; MAX_SWITCHES],
            [0.0; MAX_SWITCHES],
            [0.0; MAX_SWITCHES],
            [0.0; MAX_SWITCHES],
        );
        // Each pass either accepts `y1` (no crossing) or moves `y` to the earliest crossing.
        for _ in 0..4 * MAX_SWITCHES + 4 {
            sys.switches(y, f0, &mut s0[..m], &mut r0[..m]);
            sys.switches(y1, f0, &mut s1[..m], &mut r1[..m]);
            let crossing = (0..m).any(|j| !skipped(skip, j) && s0[j] * s1[j] < 0.0);
            if !crossing {
                break;
            }
            sys.rhs_in_mode(y1, &mut f1, mode.as_slice());
            bump(&mut self.stats.rhs_evaluations, 1);
            sys.switches(y1, &f1, &mut s1[..m], &mut r1[..m]);
            let mut theta = [f64::INFINITY; MAX_SWITCHES];
            for j in 0..m {
                if !skipped(skip, j) && s0[j] * s1[j] < 0.0 {
                    theta[j] = hermite_root(rest, s0[j], r0[j], s1[j], r1[j]);
                }
            }
            let first = theta[..m].iter().copied().fold(f64::INFINITY, f64::min);
            if !first.is_finite() {
                break;
            }
            // Every surface crossed at the first instant (to rounding) is crossed together:
            // a symmetric trajectory crosses two at once.
            skip = 0;
            for j in 0..m {
                if theta[j] <= first + 1e-12 {
                    skip |= 1 << j;
                    mode.flip_to(j, s1[j]);
                }
            }
            let h_event = first * rest;
            if h_event <= rest * 1e-12 {
                continue;
            }
            // Integrate to the crossing (on the near side), then take the rest of the step
            // from there on the far side.
            let mut near = *mode;
            for (j, &side) in s0.iter().enumerate().take(m) {
                if skipped(skip, j) {
                    near.flip_to(j, side);
                }
            }
            let mut ye = [0.0; N];
            self.piece(sys, y, f0, h_event, settings, &near, &mut ye);
            *y = ye;
            bump(&mut self.stats.accepted_steps, 1);
            bump(&mut self.stats.located_crossings, 1);
            observe(y, h_event);
            rest -= h_event;
            sys.rhs_in_mode(y, f0, mode.as_slice());
            bump(&mut self.stats.rhs_evaluations, 1);
            self.piece(sys, y, f0, rest, settings, mode, y1);
        }
        *y = *y1;
        bump(&mut self.stats.accepted_steps, 1);
        observe(y, rest);
        if all_finite(y) {
            Ok(())
        } else {
            Err(SolverError::NonFinite { at: h })
        }
    }

    /// One Gill step (fixed variant) or one step-doubled step (varying variant) of `h`.
    #[allow(clippy::too_many_arguments)]
    fn piece<const N: usize, S: OdeSystem<N> + ?Sized>(
        &mut self,
        sys: &S,
        y: &[f64; N],
        f0: &[f64; N],
        h: f64,
        settings: &SolverSettings,
        mode: &Mode,
        out: &mut [f64; N],
    ) {
        let mode = mode.as_slice();
        if settings.adaptive {
            let mut half = [0.0; N];
            let mut fh = [0.0; N];
            gill_step_in_mode(sys, y, f0, 0.5 * h, &mut half, mode);
            sys.rhs_in_mode(&half, &mut fh, mode);
            gill_step_in_mode(sys, &half, &fh, 0.5 * h, out, mode);
            bump(&mut self.stats.rhs_evaluations, 7);
        } else {
            gill_step_in_mode(sys, y, f0, h, out, mode);
            bump(&mut self.stats.rhs_evaluations, 3);
        }
    }

    fn advance_adaptive<const N: usize, S, O>(
        &mut self,
        sys: &S,
        y: &mut [f64; N],
        span: f64,
        settings: &SolverSettings,
        observe: &mut O,
    ) -> Result<(), SolverError>
    where
        S: OdeSystem<N> + ?Sized,
        O: FnMut(&mut [f64; N], f64),
    {
        let h_cap = settings.h_max_adaptive;
        let h_floor = span * 1e-13;
        if !(self.h_next > 0.0 && self.h_next.is_finite()) {
            self.h_next = settings.h_max;
        }
        let locate = settings.locate && sys.switch_count() > 0;
        let mut mode = Mode::default();
        let mut done = 0.0;
        let mut f0 = [0.0; N];
        let (mut big, mut half, mut small, mut fh) = ([0.0; N], [0.0; N], [0.0; N], [0.0; N]);
        if locate {
            sys.rhs(y, &mut f0);
            mode.set_from(sys, y, &f0, self.h_next.min(h_cap));
        }
        let first_evaluation = self.stats.rhs_evaluations;
        while done < span {
            let used = self.stats.rhs_evaluations.wrapping_sub(first_evaluation);
            if settings.max_evaluations > 0 && used > settings.max_evaluations {
                return Err(SolverError::TooMuchWork {
                    evaluations: settings.max_evaluations,
                    at: done,
                    span,
                });
            }
            let md = mode.as_slice();
            sys.rhs_in_mode(y, &mut f0, md);
            bump(&mut self.stats.rhs_evaluations, 1);
            let remaining = span - done;
            let proposal = self.h_next.min(h_cap);
            let last = proposal >= remaining * (1.0 - 1e-10);
            let h = if last { remaining } else { proposal };
            gill_step_in_mode(sys, y, &f0, h, &mut big, md);
            gill_step_in_mode(sys, y, &f0, 0.5 * h, &mut half, md);
            sys.rhs_in_mode(&half, &mut fh, md);
            gill_step_in_mode(sys, &half, &fh, 0.5 * h, &mut small, md);
            bump(&mut self.stats.rhs_evaluations, 10);
            let mut err = 0.0_f64;
            for i in 0..N {
                let scale = settings.tolerance * (1.0 + y[i].abs().max(small[i].abs()));
                err = err.max((small[i] - big[i]).abs() / (15.0 * scale));
            }
            if !err.is_finite() {
                return Err(SolverError::NonFinite { at: done });
            }
            let factor = if err == 0.0 {
                4.0
            } else {
                (0.9 * err.powf(-0.2)).clamp(0.2, 4.0)
            };
            if err > 1.0 {
                bump(&mut self.stats.rejected_steps, 1);
                self.h_next = h * factor;
                if self.h_next < h_floor {
                    return Err(SolverError::StepSizeUnderflow {
                        h: self.h_next,
                        at: done,
                    });
                }
                continue;
            }
            if !last || factor < 1.0 {
                self.h_next = h * factor;
            }
            if locate {
                self.finish_with_location(
                    sys, y, &mut f0, &mut small, h, settings, &mut mode, observe,
                )?;
            } else {
                *y = small;
                bump(&mut self.stats.accepted_steps, 1);
                observe(y, h);
            }
            done += h;
            if last {
                break;
            }
        }
        Ok(())
    }
}

/// The side of each switching surface a step or piece is on (see
/// [`OdeSystem::rhs_in_mode`]).
#[derive(Debug, Clone, Copy, Default)]
pub(crate) struct Mode {
    signs: [i8; MAX_SWITCHES],
    len: usize,
}

fn sign(v: f64) -> i8 {
    if v > 0.0 {
        1
    } else if v < 0.0 {
        -1
    } else {
        0
    }
}

impl Mode {
    /// The sides at the start of a span of fixed substeps `h` from `y`.
    pub(crate) fn at_start<const N: usize, S: OdeSystem<N> + ?Sized>(
        sys: &S,
        y: &[f64; N],
        h: f64,
    ) -> Self {
        let mut f = [0.0; N];
        sys.rhs(y, &mut f);
        let mut mode = Self::default();
        mode.set_from(sys, y, &f, h);
        mode
    }

    /// The sides at `y`, where `f = F(y)`; a state within rounding of a surface is put on
    /// the side it is heading to.
    fn set_from<const N: usize, S: OdeSystem<N> + ?Sized>(
        &mut self,
        sys: &S,
        y: &[f64; N],
        f: &[f64; N],
        h: f64,
    ) {
        let m = sys.switch_count().min(MAX_SWITCHES);
        let (mut value, mut rate) = ([0.0; MAX_SWITCHES], [0.0; MAX_SWITCHES]);
        sys.switches(y, f, &mut value[..m], &mut rate[..m]);
        for j in 0..m {
            let near = value[j].abs() <= 1e-9 * (rate[j] * h).abs();
            self.signs[j] = if near { sign(rate[j]) } else { sign(value[j]) };
        }
        self.len = m;
    }

    /// Surface `j` has been crossed towards the side of `far`.
    fn flip_to(&mut self, j: usize, far: f64) {
        if j < self.len {
            self.signs[j] = sign(far);
        }
    }

    pub(crate) fn as_slice(&self) -> &[i8] {
        &self.signs[..self.len]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// y'' = −k y with k = 1e8: a stiff oscillator (ω = 1e4) that step doubling at a tight
    /// tolerance resolves only with steps near 1e-4.
    struct Stiff;
    impl OdeSystem<2> for Stiff {
        fn rhs(&self, y: &[f64; 2], dy: &mut [f64; 2]) {
            dy[0] = y[1];
            dy[1] = -1e8 * y[0];
        }
    }

    #[test]
    fn counters_near_their_maximum_wrap_instead_of_overflowing() {
        // A restored state may hold any counter values (cargo-fuzz, target deserialize:
        // "attempt to add with overflow" in a build with overflow checks, e.g. `cargo test`).
        let full = Stats {
            rhs_evaluations: u64::MAX,
            accepted_steps: u64::MAX,
            rejected_steps: u64::MAX,
            located_crossings: u64::MAX,
        };
        for adaptive in [false, true] {
            let settings = SolverSettings {
                h_max: 1e-5,
                adaptive,
                tolerance: 1e-6,
                h_max_adaptive: 1e-5,
                locate: false,
                max_evaluations: 100_000,
            };
            let mut integrator = Integrator {
                h_next: 0.0,
                stats: full,
            };
            let mut y = [1.0, 0.0];
            integrator
                .advance(&Stiff, &mut y, 1e-3, &settings, |_, _| {})
                .expect("a short span");
            assert!(
                integrator.stats.rhs_evaluations < 100_000,
                "{:?}",
                integrator.stats
            );
        }
    }

    #[test]
    fn the_varying_step_variant_stops_at_its_work_limit() {
        // Found by the ABI fuzzer: kb3 = 1e18 N/m with adaptive stepping made one
        // fmi2DoStep of 1 s run for many minutes (the a-priori substep check counts steps
        // of h_max_adaptive). Now the call fails after max_evaluations.
        let settings = SolverSettings {
            h_max: 0.1,
            adaptive: true,
            tolerance: 1e-10,
            h_max_adaptive: 0.1,
            locate: false,
            max_evaluations: 100_000,
        };
        let mut integrator = Integrator::new();
        let mut y = [1.0, 0.0];
        let err = integrator
            .advance(&Stiff, &mut y, 100.0, &settings, |_, _| {})
            .expect_err("too much work");
        assert!(
            matches!(
                err,
                SolverError::TooMuchWork {
                    evaluations: 100_000,
                    ..
                }
            ),
            "{err}"
        );
        assert!(integrator.stats.rhs_evaluations <= 100_000 + 20);
        // Without the limit a short span completes.
        let unlimited = SolverSettings {
            max_evaluations: 0,
            ..settings
        };
        let mut y = [1.0, 0.0];
        Integrator::new()
            .advance(&Stiff, &mut y, 1e-2, &unlimited, |_, _| {})
            .expect("a short span");
    }

    #[test]
    fn hermite_root_finds_root_of_cubic_interpolant() {
        // s(θ) = θ − 0.3 on a unit step: s0 = −0.3, s1 = 0.7, rates 1.
        let th = hermite_root(1.0, -0.3, 1.0, 0.7, 1.0);
        assert!((th - 0.3).abs() < 1e-14, "{th}");
        // s(θ) = θ² − 0.5 with h = 2: s(t) = (t/2)² − 0.5 → rates 0 and 1.
        let th = hermite_root(2.0, -0.5, 0.0, 0.5, 1.0);
        assert!((th - 0.5_f64.sqrt()).abs() < 1e-14, "{th}");
    }

    #[test]
    fn hermite_root_agrees_with_bisection_on_many_cubics() {
        // Pseudo-random brackets (s0, s1 of opposite signs, any rates); where the cubic
        // has one root in (0, 1) the result is bisection's to 1e-14, and always a root of
        // the interpolant inside the bracket.
        let mut state = 0x9e37_79b9_7f4a_7c15_u64;
        let mut next = || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            (state >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
        };
        let mut single = 0;
        for _ in 0..20_000 {
            let h = 10f64.powf(3.0 * next());
            let (s0, s1) = (next() * 1e-3, next() * 1e-3);
            if s0 * s1 >= 0.0 {
                continue;
            }
            let (r0, r1) = (next() * 1e-3 / h, next() * 1e-3 / h);
            let th = hermite_root(h, s0, r0, s1, r1);
            assert!(th > 0.0 && th < 1.0, "{th}");
            let f = |t: f64| hermite(t, h, s0, r0, s1, r1);
            let scale = s0.abs() + s1.abs() + h * (r0.abs() + r1.abs());
            assert!(f(th).abs() <= 1e-13 * scale, "{} at {th}", f(th));
            let changes = (1..=1000)
                .filter(|&i| f((i - 1) as f64 / 1000.0) * f(i as f64 / 1000.0) < 0.0)
                .count();
            if changes == 1 {
                single += 1;
                let (mut lo, mut hi) = (0.0, 1.0);
                for _ in 0..60 {
                    let mid = 0.5 * (lo + hi);
                    if (f(mid) < 0.0) == (s0 < 0.0) {
                        lo = mid;
                    } else {
                        hi = mid;
                    }
                }
                assert!((th - lo).abs() < 1e-14, "{th} against {lo}");
            }
        }
        assert!(single > 5_000, "{single}");
    }
}
