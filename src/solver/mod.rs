//! Gill's fourth-order Runge–Kutta method and the steppers built on it.
//!
//! The solver knows nothing of gears or FMI: it integrates any autonomous system
//! `y' = F(y)` of fixed dimension `N` given through [`OdeSystem`], optionally with
//! piecewise-smooth switching surfaces given through the same trait.
//!
//! References: S. Gill, "A process for the step-by-step integration of differential
//! equations in an automatic digital computing machine", Proc. Cambridge Phil. Soc. 47
//! (1951) 96–108; E. Hairer, S. P. Nørsett, G. Wanner, *Solving Ordinary Differential
//! Equations I*, §II.4 (step doubling) and §II.6 (dense output / event location).
#![forbid(unsafe_code)]

mod gill;
mod lanes;
mod stepper;

pub use gill::{gill_step, gill_step_generic, gill_step_in_mode, GillTableau, GILL};
pub(crate) use lanes::each_index;
pub use lanes::{all_finite, Lane, Lanes, StepCache};
pub(crate) use stepper::Mode;
pub use stepper::{Integrator, SolverError, SolverSettings, Stats, MAX_SUBSTEPS};

/// Most switching functions a system may declare.
pub const MAX_SWITCHES: usize = 8;

/// An autonomous ODE system `y' = F(y)` with `N` states.
pub trait OdeSystem<const N: usize> {
    /// Evaluates the vector field: `dy = F(y)`.
    fn rhs(&self, y: &[f64; N], dy: &mut [f64; N]);

    /// Evaluates the vector field with the sides of the switching surfaces given:
    /// `mode[j]` is the sign (−1, 0, +1) of switching function `j` throughout the step or
    /// piece being taken (with crossing location, a piece never crosses a surface). A
    /// field that is continuous across the surfaces ignores it (the default); one whose
    /// definition jumps there (a Jacobian, say) uses it so that a stage evaluated exactly on
    /// a surface is not assigned a side by rounding. An empty `mode` means: decide from `y`.
    fn rhs_in_mode(&self, y: &[f64; N], dy: &mut [f64; N], mode: &[i8]) {
        let _ = mode;
        self.rhs(y, dy);
    }

    /// One fixed step from `y`: writes `f0 = F(y)` (in `mode`) and into `out` the Gill step
    /// of size `h` (every stage in `mode`). `cache` is the system's own, kept by the caller
    /// from one step to the next (see [`StepCache`]). Default: [`OdeSystem::rhs_in_mode`] and
    /// [`gill_step_in_mode`]; a system may fuse the two (same results to rounding).
    #[inline]
    fn substep(
        &self,
        y: &[f64; N],
        f0: &mut [f64; N],
        h: f64,
        out: &mut [f64; N],
        mode: &[i8],
        cache: &mut StepCache,
    ) {
        self.rhs_in_mode(y, f0, mode);
        self.step_from(y, f0, h, out, mode, cache);
    }

    /// The Gill step of size `h` from `y` with `f0 = F(y)` given, every stage in `mode`,
    /// into `out` ([`gill_step_in_mode`] calls it). Default: [`gill_step_generic`]; a system
    /// may fuse the stages (same results to rounding), keeping values in `cache`.
    #[inline]
    fn step_from(
        &self,
        y: &[f64; N],
        f0: &[f64; N],
        h: f64,
        out: &mut [f64; N],
        mode: &[i8],
        cache: &mut StepCache,
    ) {
        let _ = cache;
        gill_step_generic(self, y, f0, h, out, mode);
    }

    /// Whether the step `y → y1` crosses one of the switching surfaces, if the system can
    /// tell from the states alone (the same test as the signs of [`OdeSystem::switches`] at
    /// both ends); None: ask `switches`.
    #[inline]
    fn crosses(&self, y: &[f64; N], y1: &[f64; N]) -> Option<bool> {
        let _ = (y, y1);
        None
    }

    /// Number of switching functions `s_j(y)` (at most [`MAX_SWITCHES`]) whose zero
    /// crossings the stepper locates when asked to. Default: none.
    fn switch_count(&self) -> usize {
        0
    }

    /// Writes the switching function values `s_j(y)` and their rates `ds_j/dt = ∇s_j·f`
    /// for `j < switch_count()`.
    fn switches(&self, _y: &[f64; N], _f: &[f64; N], _value: &mut [f64], _rate: &mut [f64]) {}
}
