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
