//! The full oscillatory state through FMI (`state[i]`, settable start values) and the
//! variational outputs built on it: the monodromy matrix of a step, the derivative of the
//! step's end state with respect to a parameter, and the Lyapunov spectrum.

#![cfg(any(
    target_arch = "x86_64",
    all(target_arch = "aarch64", not(target_vendor = "apple"))
))]

mod abi_support;
mod oracle;

use abi_support::{Fmu, InstantiateArgs, OK};
use combining_gear::gear::GearVar;
use combining_gear::instance::State;
use combining_gear::spur::{SpurVar, SPUR_INFO};

/// Value reference of `state[1]`.
const STATE_BASE: u32 = GearVar::State1 as u32;

fn state_vrs(n: usize) -> Vec<u32> {
    (0..n as u32).map(|i| STATE_BASE + i).collect()
}

/// A start vector with a component on every state (contact on both meshes, some motion).
fn start_vector() -> Vec<f64> {
    (0..22)
        .map(|i| match i {
            9 => 0.25,
            10 => 0.3,
            20 => -0.01,
            21 => 0.02,
            _ => 1e-3 * (1.0 + i as f64) * if i % 2 == 0 { 1.0 } else { -1.0 },
        })
        .collect()
}

#[test]
fn state_names_the_22_oscillatory_states_in_model_order() {
    let fmu = Fmu::new("state-order");
    assert_eq!(fmu.setup(0.0, None), OK);
    assert_eq!(fmu.enter_init(), OK);
    let x = start_vector();
    assert_eq!(fmu.set_real(&state_vrs(22), &x), OK);
    // The four deflection variables read the same start values as their state numbers.
    let named = fmu
        .get_real(&[
            GearVar::Delta13 as u32,
            GearVar::Delta23 as u32,
            GearVar::Delta13Rate as u32,
            GearVar::Delta23Rate as u32,
        ])
        .expect("deflections");
    assert_eq!(named, vec![x[9], x[10], x[20], x[21]]);
    assert_eq!(fmu.exit_init(), OK);
    let got = fmu.get_real(&state_vrs(22)).expect("state");
    assert_eq!(got, x, "the start state is exactly the values set");
    // The bearing translations in metres are state[1..9] times bc.
    let bc = fmu.get_real(&[GearVar::Bc as u32]).expect("bc")[0];
    let x1 = fmu.get_real(&[GearVar::X1 as u32]).expect("x1")[0];
    assert_eq!(x1, x[0] * bc);
    let zb3 = fmu.get_real(&[GearVar::Zb3 as u32]).expect("zb3")[0];
    assert_eq!(zb3, x[8] * bc);
    // After initialization the start values are fixed: a set is refused.
    assert_ne!(fmu.set_real(&[STATE_BASE], &[0.5]), OK);
}

#[test]
fn a_deflection_and_its_state_number_are_one_value_the_last_set_wins() {
    let fmu = Fmu::new("alias");
    assert_eq!(fmu.setup(0.0, None), OK);
    assert_eq!(fmu.enter_init(), OK);
    let d13 = GearVar::Delta13 as u32;
    let s10 = GearVar::State10 as u32;
    assert_eq!(fmu.set_real(&[d13], &[0.4]), OK);
    assert_eq!(fmu.get_real(&[s10]).expect("state[10]"), vec![0.4]);
    assert_eq!(fmu.set_real(&[s10], &[-0.2]), OK);
    assert_eq!(fmu.get_real(&[d13]).expect("delta13"), vec![-0.2]);
    // Both in one call: the later element wins, as for any repeated reference.
    assert_eq!(fmu.set_real(&[s10, d13], &[0.1, 0.7]), OK);
    assert_eq!(fmu.exit_init(), OK);
    assert_eq!(fmu.get_real(&[s10, d13]).expect("read"), vec![0.7, 0.7]);
}

#[test]
fn reset_set_start_and_initialize_reproduce_a_run_bit_for_bit() {
    // The shooting loop: reset, set the 22 states, initialise, step one period, read.
    let fmu = Fmu::in_state("shoot", State::StepComplete);
    let period = fmu
        .get_real(&[GearVar::MeshPeriod as u32])
        .expect("mesh period")[0];
    let run = |x: &[f64]| -> Vec<f64> {
        assert_eq!(fmu.reset(), OK);
        assert_eq!(fmu.setup(0.0, None), OK);
        assert_eq!(fmu.enter_init(), OK);
        assert_eq!(fmu.set_real(&state_vrs(22), x), OK);
        assert_eq!(fmu.exit_init(), OK);
        assert_eq!(fmu.do_step(0.0, period), OK);
        fmu.get_real(&state_vrs(22)).expect("end state")
    };
    let x = start_vector();
    let a = run(&x);
    let b = run(&x);
    assert_eq!(a, b);
    assert_ne!(a, x);
    // The end state of one period is the start of the next: two steps equal reset, start
    // at the end of the first, one step (time excitation: the mesh phase is 0 again).
    assert_eq!(fmu.do_step(period, period), OK);
    let two = fmu.get_real(&state_vrs(22)).expect("two periods");
    let again = run(&a);
    for i in 0..22 {
        assert!(
            (two[i] - again[i]).abs() <= 1e-12 * (1.0 + two[i].abs()),
            "state[{}]: {} vs {}",
            i + 1,
            two[i],
            again[i]
        );
    }
}

#[test]
fn spur_gear_pair_states_are_x_and_x_rate() {
    let mut args = InstantiateArgs::new("spur-state", false);
    args.guid = Some(std::ffi::CString::new(SPUR_INFO.guid()).expect("GUID has no NUL"));
    let spur = Fmu::with_args(&args);
    assert_eq!(spur.setup(0.0, None), OK);
    assert_eq!(spur.enter_init(), OK);
    let s = [SpurVar::State1 as u32, SpurVar::State2 as u32];
    assert_eq!(s[0], STATE_BASE, "both models number their states alike");
    assert_eq!(spur.set_real(&s, &[1.2, -0.3]), OK);
    assert_eq!(
        spur.get_real(&[SpurVar::X as u32, SpurVar::XRate as u32])
            .expect("x"),
        vec![1.2, -0.3]
    );
    assert_eq!(
        spur.set_real(&[SpurVar::X as u32], &[0.9]),
        OK,
        "{:?}",
        spur.log()
    );
    assert_eq!(spur.exit_init(), OK);
    assert_eq!(spur.get_real(&s).expect("state"), vec![0.9, -0.3]);
}

// ---------------------------------------------------------------------------------------
// The monodromy matrix and the parameter derivative, against difference quotients of the
// map x(start) -> x(end of one step) computed through the settable start state
// ---------------------------------------------------------------------------------------

use combining_gear::gear::GearSlave;
use combining_gear::slave::Slave;
use combining_gear::spur::SpurSlave;

const P: usize = 22;
const MONODROMY_BASE: u32 = combining_gear::variational::MONODROMY_BASE;
const DERIVATIVE_BASE: u32 = combining_gear::variational::PARAMETER_DERIVATIVE_BASE;
const SPECTRUM_BASE: u32 = combining_gear::variational::SPECTRUM_BASE;

/// A CombiningGear slave at ω, Eₙ with `extra` settings (value reference, value), started
/// at `x` (the 22 oscillatory states), initialised.
fn gear_at(omega: f64, en: f64, x: &[f64], extra: &[(GearVar, f64)]) -> GearSlave {
    let mut s = GearSlave::new();
    s.set_real(GearVar::Omega as u32, omega);
    s.set_real(GearVar::En as u32, en);
    for &(v, value) in extra {
        match v {
            GearVar::Monodromy => s.set_boolean(v as u32, value != 0.0),
            GearVar::MonodromyParameter | GearVar::Lyapunov | GearVar::StepsPerPeriod => {
                s.set_integer(v as u32, value as i32)
            }
            _ => s.set_real(v as u32, value),
        }
    }
    for (i, &xi) in x.iter().enumerate() {
        s.set_real(STATE_BASE + i as u32, xi);
    }
    s.initialize().expect("initialises");
    s
}

fn read_state(s: &dyn Slave, n: usize) -> Vec<f64> {
    (0..n as u32).map(|i| s.get_real(STATE_BASE + i)).collect()
}

/// The state after `periods` mesh periods from rest at ω, Eₙ (a point of the attractor,
/// at mesh phase 0). From rest the trajectory stays on the symmetric subspace, where both
/// meshes cross the backlash boundaries at the same instant.
fn attractor_point(omega: f64, en: f64, periods: usize) -> Vec<f64> {
    let mut s = gear_at(omega, en, &[0.0; P], &[]);
    let period = s.get_real(GearVar::MeshPeriod as u32);
    for _ in 0..periods {
        s.do_step(period).expect("transient");
    }
    read_state(&s, P)
}

/// [`attractor_point`] moved off the symmetric subspace (Δ23 + 0.01), so that the meshes
/// cross at distinct instants. There the stepper's map is as smooth as the flow; at a
/// simultaneous crossing of both meshes it is not: the located crossing times of the
/// perturbed trajectories (two crossings a hair apart, located one after the other) and of
/// the reference (one crossing of both) come from different interpolations, which gives
/// the map a kink of the order of the location error divided by the perturbation, and its
/// difference quotients a spurious part (up to 3e-3 of the matrix's scale). The flow itself
/// is C¹ there, and the monodromy matrix is continuous across the subspace.
fn asymmetric_point(omega: f64, en: f64, periods: usize) -> Vec<f64> {
    let mut x = attractor_point(omega, en, periods);
    x[10] += 0.01;
    x
}

/// The monodromy matrix of one mesh period from `x` (row-major), the end state and the
/// number of located crossings in the step.
fn gear_monodromy(omega: f64, en: f64, x: &[f64]) -> (Vec<f64>, Vec<f64>, u64) {
    let mut s = gear_at(omega, en, x, &[(GearVar::Monodromy, 1.0)]);
    let period = s.get_real(GearVar::MeshPeriod as u32);
    let before = s.stats().located_crossings;
    s.do_step(period).expect("step");
    let m = (0..(P * P) as u32)
        .map(|k| s.get_real(MONODROMY_BASE + k))
        .collect();
    (m, read_state(&s, P), s.stats().located_crossings - before)
}

/// Central difference quotients of the one-period map at `x` with step `h`: column j.
fn gear_quotients(omega: f64, en: f64, x: &[f64], h: f64) -> Vec<Vec<f64>> {
    let end = |x: &[f64]| {
        let mut s = gear_at(omega, en, x, &[]);
        let period = s.get_real(GearVar::MeshPeriod as u32);
        s.do_step(period).expect("step");
        read_state(&s, P)
    };
    (0..P)
        .map(|j| {
            let (mut up, mut down) = (x.to_vec(), x.to_vec());
            up[j] += h;
            down[j] -= h;
            let (a, b) = (end(&up), end(&down));
            (0..P).map(|i| (a[i] - b[i]) / (2.0 * h)).collect()
        })
        .collect()
}

/// Largest |M − DQ| over the matrix, relative to the largest |M|.
fn compare(m: &[f64], dq: &[Vec<f64>]) -> f64 {
    let scale = m.iter().fold(0.0_f64, |a, v| a.max(v.abs()));
    let mut worst = 0.0_f64;
    for i in 0..P {
        for j in 0..P {
            worst = worst.max((m[i * P + j] - dq[j][i]).abs());
        }
    }
    worst / scale
}

fn check_against_quotients(omega: f64, en: f64, x: &[f64], what: &str) -> u64 {
    let (m, end, crossings) = gear_monodromy(omega, en, x);
    // The reference trajectory with the variational equations is the one without them to
    // rounding (the fused substep and the generic one round differently).
    let plain = {
        let mut s = gear_at(omega, en, x, &[]);
        let period = s.get_real(GearVar::MeshPeriod as u32);
        s.do_step(period).expect("step");
        read_state(&s, P)
    };
    for i in 0..P {
        assert!(
            (end[i] - plain[i]).abs() <= 1e-12 * (1.0 + plain[i].abs()),
            "{what}: end state {i}"
        );
    }
    let err = compare(&m, &gear_quotients(omega, en, x, 1e-7));
    assert!(
        // The crossings' location error (fourth order in the substep) makes the stepper's
        // map differ from the flow's by parts in a million.
        err < 2e-5,
        "{what}: monodromy vs difference quotients, relative error {err:e}"
    );
    crossings
}

#[test]
fn monodromy_equals_difference_quotients_on_the_period_one_orbit_at_the_defaults() {
    let x = asymmetric_point(1.0, 0.3, 200);
    let crossings = check_against_quotients(1.0, 0.3, &x, "defaults");
    assert!(crossings >= 2, "contact is lost in the step: {crossings}");
}

#[test]
fn monodromy_equals_difference_quotients_on_a_chaotic_attractor() {
    let x = asymmetric_point(0.76, 1.2, 150);
    check_against_quotients(0.76, 1.2, &x, "omega 0.76, En 1.2");
}

#[test]
fn the_saltation_matrix_at_a_located_crossing_is_the_identity() {
    // A contact-losing state: large transmission error, both meshes leave contact and come
    // back within the step. The map is differentiated across the located crossings with
    // no jump in the fundamental matrix, and the difference quotients agree.
    let x = asymmetric_point(1.4, 1.0, 100);
    let crossings = check_against_quotients(1.4, 1.0, &x, "omega 1.4, En 1");
    assert!(
        crossings >= 2,
        "the step crosses the backlash boundaries: {crossings}"
    );
}

#[test]
fn parameter_derivative_equals_difference_quotients_in_omega_and_en() {
    let x = asymmetric_point(1.0, 0.3, 100);
    for (param, value) in [
        (GearVar::Omega, 1.0),
        (GearVar::En, 0.3),
        (GearVar::B, 0.093),
    ] {
        let extra = [
            (GearVar::Monodromy, 1.0),
            (GearVar::MonodromyParameter, f64::from(param as u32)),
        ];
        let mut s = gear_at(1.0, 0.3, &x, &extra);
        // The span is held, in seconds: a little less than one mesh period of the nominal
        // parameters, so that ω ± h take the same number of substeps (⌈span/h_max⌉ with
        // h_max = 2π/(128 ω)) and the quotient sees no change of discretisation.
        let period = 0.9999 * s.get_real(GearVar::MeshPeriod as u32);
        s.do_step(period).expect("step");
        let d: Vec<f64> = (0..P as u32)
            .map(|i| s.get_real(DERIVATIVE_BASE + i))
            .collect();
        let h = 1e-6;
        let end = |v: f64| {
            let mut s = gear_at(1.0, 0.3, &x, &[(param, v)]);
            s.do_step(period).expect("step");
            read_state(&s, P)
        };
        let (a, b) = (end(value + h), end(value - h));
        let scale = d.iter().fold(0.0_f64, |m, v| m.max(v.abs()));
        assert!(scale > 1e-3, "{param:?}: a derivative that is not 0");
        for i in 0..P {
            let dq = (a[i] - b[i]) / (2.0 * h);
            assert!(
                (d[i] - dq).abs() < 1e-5 * scale,
                "{param:?}: d state[{}]/dp = {} vs {dq}",
                i + 1,
                d[i]
            );
        }
    }
}

#[test]
fn monodromy_is_refused_in_angle_excitation_with_lyapunov_and_for_a_fixed_parameter() {
    let mut s = GearSlave::new();
    s.set_boolean(GearVar::Monodromy as u32, true);
    s.set_integer(GearVar::Excitation as u32, 2);
    let err = s.initialize().expect_err("angle excitation");
    assert!(err.to_string().contains("time excitation"), "{err}");
    let mut s = GearSlave::new();
    s.set_boolean(GearVar::Monodromy as u32, true);
    s.set_integer(GearVar::Lyapunov as u32, 2);
    let err = s.initialize().expect_err("with lyapunov");
    assert!(err.to_string().contains("cannot be combined"), "{err}");
    let s = GearSlave::new();
    let err = s
        .check_set(
            GearVar::MonodromyParameter as u32,
            f64::from(GearVar::Mn as u32),
        )
        .expect_err("mn is fixed");
    assert!(err.contains("no tunable Real parameter"), "{err}");
    assert!(s
        .check_set(
            GearVar::MonodromyParameter as u32,
            f64::from(GearVar::TL as u32)
        )
        .is_ok());
    // In an ensemble.
    let mut s = GearSlave::new();
    s.set_boolean(GearVar::Monodromy as u32, true);
    s.set_integer(GearVar::EnsembleSize as u32, 2);
    let err = s.initialize().expect_err("ensemble");
    assert!(err.to_string().contains("ensemble_size"), "{err}");
    let mut s = GearSlave::new();
    s.set_integer(GearVar::Lyapunov as u32, 3);
    s.set_integer(GearVar::EnsembleSize as u32, 2);
    assert!(s.initialize().is_err(), "the spectrum in an ensemble");
}

#[test]
fn monodromy_survives_a_saved_state_and_switches_during_the_run() {
    let x = attractor_point(1.0, 0.3, 20);
    let mut s = gear_at(1.0, 0.3, &x, &[]);
    let period = s.get_real(GearVar::MeshPeriod as u32);
    // Off: the identity.
    assert_eq!(s.get_real(MONODROMY_BASE), 1.0);
    assert_eq!(s.get_real(MONODROMY_BASE + 1), 0.0);
    s.do_step(period).expect("step");
    // Switched on between steps (tunable): the next step's matrix.
    assert!(s.check_set(GearVar::Monodromy as u32, 1.0).is_ok());
    s.set_boolean(GearVar::Monodromy as u32, true);
    s.do_step(period).expect("step");
    let m: Vec<f64> = (0..(P * P) as u32)
        .map(|k| s.get_real(MONODROMY_BASE + k))
        .collect();
    assert_ne!(m[0], 1.0);
    let mut bytes = Vec::new();
    s.encode(&mut bytes);
    let mut t = GearSlave::new();
    t.decode(&bytes).expect("decode");
    for k in 0..(P * P) as u32 {
        assert_eq!(t.get_real(MONODROMY_BASE + k), m[k as usize]);
    }
    // The next step starts again from the identity: its matrix is that of a fresh start
    // at the state it starts from (time excitation: the mesh phase is 0 there as here).
    t.do_step(period).expect("step");
    let (fresh, _, _) = gear_monodromy(1.0, 0.3, &read_state(&s, P));
    #[allow(clippy::needless_range_loop)] // index form of the elimination / Gram-Schmidt
    for k in 0..P * P {
        let got = t.get_real(MONODROMY_BASE + k as u32);
        assert!(
            (got - fresh[k]).abs() < 1e-9 * (1.0 + fresh[k].abs()),
            "entry {k}: {got} vs {}",
            fresh[k]
        );
    }
}

// ---------------------------------------------------------------------------------------
// SpurGearPair
// ---------------------------------------------------------------------------------------

fn spur_at(x: [f64; 2], settings: &[(SpurVar, f64)]) -> SpurSlave {
    let mut s = SpurSlave::new();
    for &(v, value) in settings {
        match v {
            SpurVar::Monodromy => s.set_boolean(v as u32, value != 0.0),
            SpurVar::MonodromyParameter | SpurVar::Lyapunov | SpurVar::StepsPerPeriod => {
                s.set_integer(v as u32, value as i32)
            }
            _ => s.set_real(v as u32, value),
        }
    }
    s.set_real(SpurVar::State1 as u32, x[0]);
    s.set_real(SpurVar::State2 as u32, x[1]);
    s.initialize().expect("initialises");
    s
}

#[test]
fn spur_monodromy_in_contact_is_the_matrix_exponential_of_the_linear_oscillator() {
    // Fm = 0.1, Fa = 0.02, ω = 0.8, α = 0: the no-impact orbit about x = 1.1 with amplitude
    // 0.035 stays in contact, where x'' + 2ζx' + x = 1 + Fm + Fa ω² cos φ is linear with
    // constant coefficients: M = exp(A T), A = [[0, 1], [−1, −2ζ]], multipliers
    // exp((−ζ ± i√(1−ζ²)) T).
    let zeta: f64 = 0.05;
    let mut s = spur_at(
        [1.1, 0.0],
        &[(SpurVar::Monodromy, 1.0), (SpurVar::StepsPerPeriod, 512.0)],
    );
    let t = s.get_real(SpurVar::MeshPeriod as u32);
    for _ in 0..3 {
        s.do_step(t).expect("step");
        let x = s.get_real(SpurVar::X as u32);
        assert!(x > 1.0, "in contact: x = {x}");
    }
    let m: Vec<f64> = (0..4).map(|k| s.get_real(MONODROMY_BASE + k)).collect();
    let wd = (1.0 - zeta * zeta).sqrt();
    let (e, c, sn) = ((-zeta * t).exp(), (wd * t).cos(), (wd * t).sin() / wd);
    // exp(A t) = e^{−ζt} (cos(ω_d t) I + sin(ω_d t)/ω_d (A + ζ I)).
    let want = [e * (c + sn * zeta), e * sn, -e * sn, e * (c - sn * zeta)];
    for k in 0..4 {
        assert!(
            (m[k] - want[k]).abs() < 1e-8,
            "M[{k}] = {} vs {}",
            m[k],
            want[k]
        );
    }
    // The multipliers: trace 2 e^{−ζT} cos(ω_d T), determinant e^{−2ζT}.
    let (tr, det) = (m[0] + m[3], m[0] * m[3] - m[1] * m[2]);
    assert!((tr - 2.0 * e * c).abs() < 1e-8);
    assert!((det - (-2.0 * zeta * t).exp()).abs() < 1e-8);
}

#[test]
fn spur_monodromy_and_parameter_derivative_equal_difference_quotients_with_impacts() {
    // ω = 0.8 with a large excitation: the orbit leaves contact and impacts.
    let base = [(SpurVar::Fa, 0.3), (SpurVar::Omega, 0.8)];
    let x0 = {
        let mut s = spur_at([1.1, 0.0], &base);
        let t = s.get_real(SpurVar::MeshPeriod as u32);
        for _ in 0..50 {
            s.do_step(t).expect("transient");
        }
        [
            s.get_real(SpurVar::X as u32),
            s.get_real(SpurVar::XRate as u32),
        ]
    };
    let mut with = base.to_vec();
    with.push((SpurVar::Monodromy, 1.0));
    with.push((SpurVar::MonodromyParameter, f64::from(SpurVar::Fa as u32)));
    let mut s = spur_at(x0, &with);
    let t = s.get_real(SpurVar::MeshPeriod as u32);
    let before = s.stats().located_crossings;
    s.do_step(t).expect("step");
    assert!(
        s.stats().located_crossings > before,
        "the step crosses the boundaries"
    );
    let m: Vec<f64> = (0..4).map(|k| s.get_real(MONODROMY_BASE + k)).collect();
    let d: Vec<f64> = (0..2).map(|k| s.get_real(DERIVATIVE_BASE + k)).collect();
    let end = |x: [f64; 2], fa: f64| {
        let mut s = spur_at(x, &[(SpurVar::Fa, fa), (SpurVar::Omega, 0.8)]);
        s.do_step(t).expect("step");
        [
            s.get_real(SpurVar::X as u32),
            s.get_real(SpurVar::XRate as u32),
        ]
    };
    let h = 1e-7;
    for j in 0..2 {
        let (mut up, mut down) = (x0, x0);
        up[j] += h;
        down[j] -= h;
        let (a, b) = (end(up, 0.3), end(down, 0.3));
        for i in 0..2 {
            let dq = (a[i] - b[i]) / (2.0 * h);
            assert!(
                // The crossings' location error (fourth order in the substep) makes the
                // stepper's map differ from the flow's by a few parts in a million.
                (m[i * 2 + j] - dq).abs() < 1e-5 * (1.0 + dq.abs()),
                "M[{i},{j}] = {} vs {dq}",
                m[i * 2 + j]
            );
        }
    }
    let (a, b) = (end(x0, 0.3 + 1e-6), end(x0, 0.3 - 1e-6));
    for i in 0..2 {
        let dq = (a[i] - b[i]) / 2e-6;
        assert!(
            (d[i] - dq).abs() < 1e-5 * (1.0 + dq.abs()),
            "dx[{i}]/dFa = {} vs {dq}",
            d[i]
        );
    }
}

// ---------------------------------------------------------------------------------------
// Lyapunov spectrum
// ---------------------------------------------------------------------------------------

/// (λ from the spectrum's first sum, λ₁ by the variational method) over `periods` mesh
/// periods after a transient, and the spectrum's sums.
fn spectrum_and_lambda1(omega: f64, en: f64, periods: usize) -> (f64, f64, Vec<f64>) {
    let x = attractor_point(omega, en, 100);
    let run = |code: f64| {
        let mut s = gear_at(omega, en, &x, &[(GearVar::Lyapunov, code)]);
        let period = s.get_real(GearVar::MeshPeriod as u32);
        s.do_step(periods as f64 * period).expect("run");
        let time = s.get_real(GearVar::LyapunovTime as u32);
        let sums: Vec<f64> = (0..P as u32)
            .map(|i| s.get_real(SPECTRUM_BASE + i))
            .collect();
        (s.get_real(GearVar::LyapunovSum as u32) / time, sums, time)
    };
    let (spectral, sums, time) = run(3.0);
    let (lambda1, _, _) = run(2.0);
    assert!(
        (sums[0] / time - spectral).abs() < 1e-15,
        "lyapunov_sum is the first sum"
    );
    (spectral, lambda1, sums.iter().map(|s| s / time).collect())
}

#[test]
fn the_largest_exponent_of_the_spectrum_is_lambda1_at_the_defaults_and_in_chaos() {
    for (omega, en, periods) in [(1.0, 0.3, 600), (0.76, 1.2, 2000)] {
        let (spectral, lambda1, exponents) = spectrum_and_lambda1(omega, en, periods);
        assert!(
            spectral > 0.01,
            "omega {omega}, En {en}: a positive largest exponent, {spectral}"
        );
        assert!(
            (spectral - lambda1).abs() < 0.1 * lambda1.abs(),
            "omega {omega}, En {en}: spectrum {spectral} vs lambda1 {lambda1}"
        );
        // The ordering QR gives: each exponent at most the one before (to the finite-time
        // spread), the last ones strongly negative.
        assert!(exponents[P - 1] < exponents[0]);
    }
}
