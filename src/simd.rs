//! The vector unit the fused substep ([`crate::model::kernel`]) runs on, chosen at run
//! time: AVX-512 (8 lanes of f64), AVX2 (4 lanes) or baseline x86-64 / any other target.
//!
//! The kernel is compiled three times from one source: once for the baseline and once
//! each inside a function with the AVX2 or AVX-512 target features enabled, where the
//! compiler may map the lane loops and 25-state stage loops onto wider registers. The
//! operations stay the same IEEE operations in the same order (Rust never fuses
//! `a * b + c`), so every unit gives the same bits; the portable build runs on any x86-64.
//!
//! Beside the substep, any [`Job`] runs on a unit ([`on_unit`]): the ensembles' lockstep
//! loop is compiled so, its per-member lane work included.
//!
//! This is the one module outside `fmi2` with `unsafe`: calling a function compiled for
//! features the CPU lacks is undefined behaviour, so each call is guarded by the run-time
//! detection of exactly the features the function enables.

use crate::model::kernel::{self, Coeffs, Kind, Rotation, Stages};
use crate::solver::Lane;

/// A vector unit.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Unit {
    /// Baseline code (SSE2 on x86-64).
    Scalar,
    /// AVX2 (4 lanes of f64).
    Avx2,
    /// AVX-512 F/DQ/VL (8 lanes of f64).
    Avx512,
}

impl Unit {
    /// Whether this CPU has the unit.
    pub fn available(self) -> bool {
        match self {
            Self::Scalar => true,
            #[cfg(target_arch = "x86_64")]
            Self::Avx2 => std::arch::is_x86_feature_detected!("avx2"),
            #[cfg(target_arch = "x86_64")]
            Self::Avx512 => {
                std::arch::is_x86_feature_detected!("avx512f")
                    && std::arch::is_x86_feature_detected!("avx512dq")
                    && std::arch::is_x86_feature_detected!("avx512vl")
            }
            #[cfg(not(target_arch = "x86_64"))]
            _ => false,
        }
    }

    /// The widest unit this CPU has.
    pub fn best() -> Self {
        [Self::Avx512, Self::Avx2]
            .into_iter()
            .find(|u| u.available())
            .unwrap_or(Self::Scalar)
    }

    /// The unit ensembles run on by default: the widest the CPU has ([`Unit::best`]).
    /// Eight AVX-512 lanes ran 10–20 % more member-periods per CPU second than four AVX2
    /// lanes on this project's Xeon (`bench_native --ensemble 600 avx512|avx2 0 strip|low`,
    /// alternated) once the kernel's stage sums were unrolled for them
    /// ([`crate::model::kernel`]); before, they ran at half the rate.
    /// [`crate::ensemble::Ensemble::with_unit`] picks another.
    pub fn for_ensembles() -> Self {
        Self::best()
    }

    /// f64 lanes of one register of the unit (1 for the baseline).
    pub fn lanes(self) -> usize {
        match self {
            Self::Scalar => 1,
            Self::Avx2 => 4,
            Self::Avx512 => 8,
        }
    }
}

/// Work to be compiled for a vector unit: [`on_unit`] runs [`Job::run`] inside a function
/// compiled with the unit's target features, into which `run` (marked `#[inline(always)]`)
/// and what it inlines are compiled, so lane loops there map onto the unit's registers.
pub trait Job {
    /// Does the work.
    fn run(self);
}

/// Runs `job` on `unit` (the baseline code if the CPU lacks it).
#[inline(always)]
pub fn on_unit<J: Job>(unit: Unit, job: J) {
    #[cfg(target_arch = "x86_64")]
    match unit {
        Unit::Avx512 if unit.available() => {
            // SAFETY: the CPU has avx512f, avx512dq and avx512vl (checked just above), the
            // only features `job_avx512` is compiled for beyond the baseline.
            return unsafe { job_avx512(job) };
        }
        Unit::Avx2 if unit.available() => {
            // SAFETY: the CPU has avx2 (checked just above), the only feature `job_avx2`
            // is compiled for beyond the baseline.
            return unsafe { job_avx2(job) };
        }
        _ => {}
    }
    let _ = unit;
    job.run();
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,avx512dq,avx512vl")]
fn job_avx512<J: Job>(job: J) {
    job.run();
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn job_avx2<J: Job>(job: J) {
    job.run();
}

/// [`kernel::substep`] on `unit` (the baseline code if the CPU lacks it), with stages of its
/// own ([`substep_with`] for a caller that keeps them).
#[allow(clippy::too_many_arguments)]
#[inline(always)]
pub fn substep<L: Lane, const M: usize>(
    unit: Unit,
    c: &Coeffs<L>,
    kind: Kind<L>,
    rot: &mut Rotation<L>,
    y: &[L; M],
    f0: &mut [L; M],
    fresh: bool,
    h: L,
    out: &mut [L; M],
) {
    substep_with(unit, c, kind, rot, y, f0, fresh, h, out, &mut Stages::new());
}

/// [`substep`] in the caller's `stages` (nothing initialised per substep).
#[allow(clippy::too_many_arguments)]
#[inline(always)]
pub fn substep_with<L: Lane, const M: usize>(
    unit: Unit,
    c: &Coeffs<L>,
    kind: Kind<L>,
    rot: &mut Rotation<L>,
    y: &[L; M],
    f0: &mut [L; M],
    fresh: bool,
    h: L,
    out: &mut [L; M],
    stages: &mut Stages<L, M>,
) {
    if fresh {
        on::<L, M, true>(unit, c, kind, rot, y, f0, h, out, stages);
    } else {
        on::<L, M, false>(unit, c, kind, rot, y, f0, h, out, stages);
    }
}

#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn on<L: Lane, const M: usize, const FRESH: bool>(
    unit: Unit,
    c: &Coeffs<L>,
    kind: Kind<L>,
    rot: &mut Rotation<L>,
    y: &[L; M],
    f0: &mut [L; M],
    h: L,
    out: &mut [L; M],
    stages: &mut Stages<L, M>,
) {
    #[cfg(target_arch = "x86_64")]
    match unit {
        Unit::Avx512 if unit.available() => {
            // SAFETY: the CPU has avx512f, avx512dq and avx512vl (checked just above), the
            // only features `substep_avx512` is compiled for beyond the baseline.
            return unsafe { substep_avx512::<L, M, FRESH>(c, kind, rot, y, f0, h, out, stages) };
        }
        Unit::Avx2 if unit.available() => {
            // SAFETY: the CPU has avx2 (checked just above), the only feature
            // `substep_avx2` is compiled for beyond the baseline.
            return unsafe { substep_avx2::<L, M, FRESH>(c, kind, rot, y, f0, h, out, stages) };
        }
        _ => {}
    }
    let _ = unit;
    kernel::substep::<L, M, FRESH>(c, kind, rot, y, f0, h, out, stages, false);
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,avx512dq,avx512vl")]
#[allow(clippy::too_many_arguments)]
fn substep_avx512<L: Lane, const M: usize, const FRESH: bool>(
    c: &Coeffs<L>,
    kind: Kind<L>,
    rot: &mut Rotation<L>,
    y: &[L; M],
    f0: &mut [L; M],
    h: L,
    out: &mut [L; M],
    stages: &mut Stages<L, M>,
) {
    // Eight lanes fill a register here: the stage sums unrolled (`kernel::substep`).
    kernel::substep::<L, M, FRESH>(c, kind, rot, y, f0, h, out, stages, L::WIDTH > 4);
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
#[allow(clippy::too_many_arguments)]
fn substep_avx2<L: Lane, const M: usize, const FRESH: bool>(
    c: &Coeffs<L>,
    kind: Kind<L>,
    rot: &mut Rotation<L>,
    y: &[L; M],
    f0: &mut [L; M],
    h: L,
    out: &mut [L; M],
    stages: &mut Stages<L, M>,
) {
    kernel::substep::<L, M, FRESH>(c, kind, rot, y, f0, h, out, stages, false);
}
