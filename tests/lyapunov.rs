//! Lyapunov tests: the FMU's two methods for the largest Lyapunov
//! exponent (two-trajectory renormalisation with L₀ = 10⁻⁴, and the variational equation)
//! agree on a chaotic and on a periodic parameter set, and λ₁ < 0 on the periodic one.
//!
//! The parameter sets were found by a scan (ω ∈ {0.76, 0.788, 0.81, 1.5, 1.7 … 2.2},
//! Eₙ ∈ [0.3, 2.5], ξ = ξ_b ∈ {0.01, 0.05, 0.1, 0.2}; 3000 to 40 000 mesh periods). Both
//! sets are the same point of the paper's Fig. 5 window (ω = 0.76, Eₙ = 1.2, defaults
//! otherwise, from the paper's rest state); only the damping differs, which is the paper's
//! Fig. 7/8 message (damping suppresses the chaos):
//!
//! | set | ξ = ξ_b | Poincaré | λ₁ two-trajectory | λ₁ variational | (128 steps/period, periods 500–3000) |
//! |---|---|---|---|---|---|
//! | chaotic  | 0.01 | no period ≤ 32 | +0.0588 | +0.0578 | 64 steps: +0.0592 / +0.0582; 256: +0.0592 / +0.0593 |
//! | periodic | 0.1  | Period-1       | −0.001738 | −0.001741 | 12 000 periods at ω = 0.788, Eₙ = 1.5: −0.00178 both |
//!
//! (Agreement: 1.7 % chaotic, 0.15 % periodic. With the tangent fix described at
//! `variational_exponent_is_independent_of_the_step_at_the_defaults`, 0.1 % on both.)
//!
//! The periodic exponent is necessarily small: the slowest linear mode (0.0793 ωₙ) has a
//! damping ratio of only ~0.023 ξ, so even at ξ = ξ_b = 0.1 it decays at 1.85·10⁻³ per τ
//! (eigenvalues of the in-contact Jacobian), which bounds how negative λ₁ gets; at the
//! default damping it is −1.85·10⁻⁴. At ω = 1.9, Eₙ = 1 (default damping) λ₁ is −1.75·10⁻⁴
//! by both methods over 40 000 periods (64 and 128 steps per period; model.md §8), consistent
//! with that bound (−9.3·10⁻⁴ would be the slowest decay at ξ = ξ_b = 0.05); a test on it
//! would need ~10⁵ τ to resolve it.
#![allow(clippy::needless_range_loop)] // index-heavy numerics read better with indices

mod common;

use combining_gear::gear::{GearSlave, GearVar};
use combining_gear::slave::Slave;
use common::*;

/// Method codes of the `lyapunov` variable.
const TWO_TRAJECTORY: i32 = 1;
const VARIATIONAL: i32 = 2;

struct Case {
    omega: f64,
    en: f64,
    xi: f64,
    xi_b: f64,
    steps_per_period: i32,
}

struct Outcome {
    /// λ₁ over the window (per unit τ).
    lambda: f64,
    /// λ₁ over the first and the second half of the window.
    halves: [f64; 2],
    /// Poincaré samples (Δ13, Δ23) once per mesh period over the last 64 periods.
    samples: Vec<[f64; 2]>,
    slave: GearSlave,
}

/// Runs `transient + window` mesh periods, one `do_step` per mesh period, and returns λ₁ as
/// the difference quotient of the outputs `lyapunov_sum` / `lyapunov_time` over the window.
fn lyapunov(c: &Case, method: i32, transient: usize, window: usize) -> Outcome {
    let mut s = GearSlave::new();
    s.set_real(GearVar::Omega as u32, c.omega);
    s.set_real(GearVar::En as u32, c.en);
    s.set_real(GearVar::Xi as u32, c.xi);
    s.set_real(GearVar::XiB as u32, c.xi_b);
    s.set_integer(GearVar::StepsPerPeriod as u32, c.steps_per_period);
    s.set_integer(GearVar::Lyapunov as u32, method);
    s.initialize().unwrap();
    assert_eq!(s.get_real(GearVar::LyapunovD0 as u32), 1e-4);
    let period = s.get_real(GearVar::MeshPeriod as u32);
    let read = |s: &GearSlave| {
        (
            s.get_real(GearVar::LyapunovSum as u32),
            s.get_real(GearVar::LyapunovTime as u32),
        )
    };
    let mut marks = Vec::new();
    let mut samples = Vec::new();
    for k in 0..transient + window {
        if k == transient || k == transient + window / 2 {
            marks.push(read(&s));
        }
        s.do_step(period).unwrap();
        if k + 64 >= transient + window {
            samples.push([
                s.get_real(GearVar::Delta13 as u32),
                s.get_real(GearVar::Delta23 as u32),
            ]);
        }
    }
    marks.push(read(&s));
    // The clock of the estimate is the dimensionless time actually integrated.
    let (t_end, t_start) = (marks[2].1, marks[0].1);
    let want = window as f64 * mesh_period_tau(c.omega);
    assert!(
        (t_end - t_start - want).abs() < 1e-9 * want,
        "{} vs {want}",
        t_end - t_start
    );
    let q = |a: (f64, f64), b: (f64, f64)| (b.0 - a.0) / (b.1 - a.1);
    Outcome {
        lambda: q(marks[0], marks[2]),
        halves: [q(marks[0], marks[1]), q(marks[1], marks[2])],
        samples,
        slave: s,
    }
}

fn mesh_period_tau(omega: f64) -> f64 {
    std::f64::consts::TAU / omega
}

/// Smallest period k ≤ 32 of the Poincaré samples (both meshes) to `tol`, if any.
fn poincare_period(samples: &[[f64; 2]], tol: f64) -> Option<usize> {
    (1..=32).find(|&k| {
        (k..samples.len()).all(|i| {
            (samples[i][0] - samples[i - k][0]).abs() < tol
                && (samples[i][1] - samples[i - k][1]).abs() < tol
        })
    })
}

fn relative_difference(a: f64, b: f64) -> f64 {
    (a - b).abs() / a.abs().max(b.abs())
}

#[test]
fn methods_agree_on_chaotic_set() {
    let case = Case {
        omega: 0.76,
        en: 1.2,
        xi: 0.01,
        xi_b: 0.01,
        steps_per_period: 128,
    };
    let two = lyapunov(&case, TWO_TRAJECTORY, 500, 2500);
    let var = lyapunov(&case, VARIATIONAL, 500, 2500);
    eprintln!(
        "chaotic ω = 0.76, Eₙ = 1.2: λ1 two-trajectory {:+.5} (halves {:+.5} {:+.5}), \
         variational {:+.5} (halves {:+.5} {:+.5}), relative difference {:.3}",
        two.lambda,
        two.halves[0],
        two.halves[1],
        var.lambda,
        var.halves[0],
        var.halves[1],
        relative_difference(two.lambda, var.lambda)
    );
    // The reference trajectories are the same (the perturbation does not feed back).
    assert_eq!(two.slave.state(), var.slave.state());
    // Not periodic up to 32 at the paper's ε₁ = 10⁻².
    assert_eq!(poincare_period(&two.samples, 1e-2), None);
    // Clearly chaotic: measured ≈ +0.059, well clear of the zero band.
    // The halves differ by ~5 % (finite-time fluctuation), so 0.03 is a safe floor.
    for out in [&two, &var] {
        assert!(out.lambda > 0.03, "λ1 = {}", out.lambda);
        assert!(
            out.halves.iter().all(|&l| l > 0.02),
            "halves {:?}",
            out.halves
        );
    }
    // The same exponent: measured 2 % apart (d0 = 10⁻⁴ against the infinitesimal tangent,
    // and the tangent's Jacobian at located crossings, see `variational_...` below).
    assert!(relative_difference(two.lambda, var.lambda) < 0.05);
}

#[test]
fn methods_agree_on_periodic_set_and_lambda_is_negative() {
    let case = Case {
        omega: 0.76,
        en: 1.2,
        xi: 0.1,
        xi_b: 0.1,
        steps_per_period: 128,
    };
    let two = lyapunov(&case, TWO_TRAJECTORY, 500, 2500);
    let var = lyapunov(&case, VARIATIONAL, 500, 2500);
    eprintln!(
        "periodic ω = 0.76, Eₙ = 1.2, ξ = ξ_b = 0.1: λ1 two-trajectory {:+.6} (halves {:+.6} {:+.6}), \
         variational {:+.6} (halves {:+.6} {:+.6}), relative difference {:.4}",
        two.lambda, two.halves[0], two.halves[1], var.lambda, var.halves[0], var.halves[1],
        relative_difference(two.lambda, var.lambda)
    );
    assert_eq!(two.slave.state(), var.slave.state());
    // Period-1 on both meshes, converged far below the paper's ε₂ = 10⁻⁴.
    assert_eq!(poincare_period(&two.samples, 1e-6), Some(1));
    // The orbit is not a trivial in-contact one: it leaves the drive flank every period
    // (so the nonsmooth parts of both methods are exercised).
    let sys = *two.slave.model();
    let y = two.slave.state();
    let changes = contact_changes(
        &sys,
        y,
        10.0 * mesh_period_tau(case.omega),
        mesh_period_tau(case.omega) / 512.0,
    );
    assert!(changes >= 10, "{changes} contact changes in 10 periods");
    // Clearly negative in both halves (measured −0.0017; the slowest linear mode bounds it
    // at about −0.00185, module comment).
    for out in [&two, &var] {
        assert!(out.lambda < -1e-3, "λ1 = {}", out.lambda);
        assert!(
            out.halves.iter().all(|&l| l < -5e-4),
            "halves {:?}",
            out.halves
        );
    }
    // Measured 0.1 % apart.
    assert!(relative_difference(two.lambda, var.lambda) < 0.03);
}

#[test]
fn default_symmetric_period_one_is_unstable_across_the_subspace() {
    // model.md §11: at the defaults the symmetric run settles on Period-1 with λ1 > 0
    // (unstable across the symmetric subspace; the FMU's perturbation breaks the symmetry).
    // Two-trajectory, measured: +0.02519 (64 steps/period), +0.02570 (128), +0.02557 (256),
    // +0.02556 (512, 1024).
    let case = Case {
        omega: 1.0,
        en: 0.3,
        xi: 0.01,
        xi_b: 0.01,
        steps_per_period: 128,
    };
    let two = lyapunov(&case, TWO_TRAJECTORY, 500, 1500);
    eprintln!("defaults: λ1 two-trajectory {:+.5}", two.lambda);
    assert_eq!(poincare_period(&two.samples, 1e-8), Some(1));
    // Bitwise symmetric reference.
    assert!(two.samples.iter().all(|s| s[0] == s[1]));
    assert!((two.lambda - 0.0256).abs() < 0.002, "λ1 = {}", two.lambda);
}

/// The variational exponent at the defaults against the step size: +0.02542 at 64, 128,
/// 256 and 512 steps per period alike (two-trajectory: +0.0250 … +0.0257).
///
/// Regression test: the tangent's Jacobian once took the dead-zone slope from each stage
/// state, so a stage evaluated exactly on Δ = ±b at a located crossing got a side chosen by
/// rounding (and the second of two simultaneous crossings of the symmetric orbit was not
/// flipped at all), an O(h) error per crossing: +0.01770 (64), +0.02693 (128), +0.02490
/// (256). The stepper now passes each piece's contact mode (`OdeSystem::rhs_in_mode`).
#[test]
fn variational_exponent_is_independent_of_the_step_at_the_defaults() {
    let run = |n: i32| {
        let case = Case {
            omega: 1.0,
            en: 0.3,
            xi: 0.01,
            xi_b: 0.01,
            steps_per_period: n,
        };
        lyapunov(&case, VARIATIONAL, 500, 1500).lambda
    };
    let reference = run(512);
    for n in [64, 128, 256] {
        let l = run(n);
        eprintln!("variational at {n} steps per period: {l:+.5} (512: {reference:+.5})");
        assert!(
            relative_difference(l, reference) < 0.02,
            "{n}: {l} vs {reference}"
        );
    }
}

/// `lyapunov` is tunable: switched on during a run, the estimate starts afresh from the
/// current state (sums at zero, a new perturbation) while the reference trajectory goes on
/// bit for bit as if nothing had been set, and the exponent over the following window agrees
/// with one computed from the start. This is what lets the harness skip λ₁ over transients
/// and on periodic cells (`gearsim.plane`).
#[test]
fn switching_the_exponent_on_mid_run_keeps_the_trajectory_and_the_estimate() {
    let case = |s: &mut GearSlave| {
        s.set_real(GearVar::Omega as u32, 0.76);
        s.set_real(GearVar::En as u32, 1.2);
    };
    let (transient, window) = (200usize, 1500usize);
    for method in [TWO_TRAJECTORY, VARIATIONAL] {
        let mut always = GearSlave::new();
        let mut switched = GearSlave::new();
        let mut never = GearSlave::new();
        case(&mut always);
        case(&mut switched);
        case(&mut never);
        always.set_integer(GearVar::Lyapunov as u32, method);
        for s in [&mut always, &mut switched, &mut never] {
            s.initialize().unwrap();
        }
        let h = always.get_real(GearVar::MeshPeriod as u32);
        let read = |s: &GearSlave| {
            (
                s.get_real(GearVar::LyapunovSum as u32),
                s.get_real(GearVar::LyapunovTime as u32),
            )
        };
        let mut mark = (0.0, 0.0);
        for k in 0..transient + window {
            if k == transient {
                mark = read(&always);
                switched.set_integer(GearVar::Lyapunov as u32, method);
                assert_eq!(read(&switched), (0.0, 0.0), "sums restart at zero");
                // Setting the value it already has restarts nothing.
                switched.do_step(h).unwrap();
                let after_one = read(&switched);
                switched.set_integer(GearVar::Lyapunov as u32, method);
                assert_eq!(read(&switched), after_one);
                always.do_step(h).unwrap();
                never.do_step(h).unwrap();
                continue;
            }
            for s in [&mut always, &mut switched, &mut never] {
                s.do_step(h).unwrap();
            }
            assert_eq!(switched.state(), always.state(), "reference, period {k}");
            assert_eq!(never.state(), always.state(), "reference, period {k}");
        }
        let (s1, t1) = read(&always);
        let reference = (s1 - mark.0) / (t1 - mark.1);
        let (s2, t2) = read(&switched);
        assert!(
            (t2 - (t1 - mark.1)).abs() < 1e-9 * t1,
            "window {t2} vs {}",
            t1 - mark.1
        );
        let fresh = s2 / t2;
        eprintln!("method {method}: switched on at period {transient}: λ₁ = {fresh:.5}, from the start: {reference:.5}");
        assert!(reference > 0.03, "chaotic set: λ₁ = {reference}");
        assert!(
            relative_difference(fresh, reference) < 0.05,
            "method {method}: switched on {fresh} vs from the start {reference}"
        );
        // Switched off, the sums stay as they were.
        switched.set_integer(GearVar::Lyapunov as u32, 0);
        switched.do_step(h).unwrap();
        assert_eq!(read(&switched), (s2, t2));
    }
}

/// The variational tangent is renormalised only when its length leaves 10^±50, and the sum
/// read at a communication point adds ln |v|; so, as with a renormalisation after every
/// substep, the sums do not depend on how a run is cut into communication steps: one step
/// per mesh period, sixteen (a drivetrain's coupling) and one step of the whole run give the
/// same bits, on the chaotic set, where the tangent passes 10⁵⁰ (ln 10⁵⁰ ≈ 115) in the run.
#[test]
fn variational_sums_do_not_depend_on_the_communication_steps() {
    let periods = 2500usize;
    let run = |per_period: usize, whole: bool| {
        let mut s = GearSlave::new();
        s.set_real(GearVar::Omega as u32, 0.76);
        s.set_real(GearVar::En as u32, 1.2);
        s.set_real(GearVar::Xi as u32, 0.01);
        s.set_real(GearVar::XiB as u32, 0.01);
        s.set_integer(GearVar::Lyapunov as u32, VARIATIONAL);
        s.initialize().unwrap();
        let period = s.get_real(GearVar::MeshPeriod as u32);
        if whole {
            s.do_step(period * periods as f64).unwrap();
        } else {
            for _ in 0..periods * per_period {
                s.do_step(period / per_period as f64).unwrap();
            }
        }
        let sum = s.get_real(GearVar::LyapunovSum as u32);
        let time = s.get_real(GearVar::LyapunovTime as u32);
        (s.state(), sum.to_bits(), time, sum)
    };
    let one = run(1, false);
    assert!(one.3 > 1e50f64.ln(), "the tangent grew by e^{} only", one.3);
    let sixteen = run(16, false);
    assert_eq!(one.0, sixteen.0, "reference state");
    assert_eq!(one.1, sixteen.1, "lyapunov_sum: {} vs {}", one.3, sixteen.3);
    let whole = run(1, true);
    assert_eq!(one.0, whole.0, "reference state");
    assert_eq!(one.1, whole.1, "lyapunov_sum: {} vs {}", one.3, whole.3);
    eprintln!("lambda1 = {:.5} over {periods} periods", one.3 / one.2);
}
