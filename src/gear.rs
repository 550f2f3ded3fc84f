//! The CombiningGear slave: the model of [`crate::model`] and Gill integration behind the
//! variable table [`GEAR_VARIABLES`].
#![forbid(unsafe_code)]

mod me;
mod members;

use crate::engine::{advance_block, Dynamics, Engine, Numerics, RECORDER_CAPACITY, SAMPLE_WIDTH};
use crate::ensemble::Ensemble;
use crate::model::{
    integral, state, Excitation, GearParameters, GearVariational, IntegralSystem, Loads,
    PairSystem, ReducedGear, Snapshot, TangentSystem, GEAR_NV, NA, NX, NY,
};
use crate::model_table;
use crate::slave::{Codec, Reader, Slave, SlaveError, Writer};
use crate::solver::{Integrator, SolverError, SolverSettings};
use crate::variables::{
    bool_param, calc_param, derivative, int_output, int_param, real_input, real_output, real_param,
    shown_in, ModelInfo, Range, Value, VarType,
    Variability::{Fixed, Tunable},
    Variable,
};
use crate::variational::{Sensitivity, SENSITIVITY_STEP};
use members::MemberVar;
pub use members::{
    COUNT_BASE, LYAPUNOV_SUM_BASE, LYAPUNOV_TIME_BASE, MAX_MEMBERS, MEMBER_CAPACITY,
    MEMBER_VALUE_BASE, SAMPLE_BASE, SLOTS, STATUS_BASE,
};
use seq_macro::seq;
use std::f64::consts::FRAC_PI_2;

const TORQUE_T0: f64 = 400.0;
const TL_BALANCED: f64 = 2.0 * TORQUE_T0 * 67.0 / 23.0;
const ANGLE: Range = Range {
    min: crate::variables::Bound::Exclusive(0.0),
    max: crate::variables::Bound::Exclusive(FRAC_PI_2),
};
const SPIRAL: Range = Range {
    min: crate::variables::Bound::Inclusive(0.0),
    max: crate::variables::Bound::Exclusive(FRAC_PI_2),
};
const PHASE: Range = Range::closed(-1e6, 1e6);

model_table! {
    /// Value references of CombiningGear.
    ///
    /// Rows are declared in the order the serialized FMU state saves their fields (the
    /// start values of the deflections first by mesh, then by rate), which is why the
    /// blocks at 50 to 53 are split.
    enum GearVar for GearSlave, snapshot Snapshot;
    @ 1 {
        Z1 = int_param("z1", 23, 1, 100_000, "Teeth of each pinion, z1 = z2"),
            field |s| s.params.z1;
        Z3 = int_param("z3", 67, 1, 100_000, "Teeth of the gear"),
            field |s| s.params.z3;
        Mn = real_param("mn", 3e-3, Some("m"), Fixed, Range::POSITIVE, "Module (outer transverse module); pitch radius r_i = mn z_i / 2"),
            field |s| s.params.mn;
        AlphaN = shown_in(real_param("alpha_n", 0.436_332_312_998_582_4, Some("rad"), Fixed, ANGLE, "Normal pressure angle, in (0, pi/2)"), "deg"),
            field |s| s.params.alpha_n;
        Beta = shown_in(real_param("beta", 0.610_865_238_198_015_3, Some("rad"), Fixed, SPIRAL, "Spiral angle of pinion and gear, in [0, pi/2)"), "deg"),
            field |s| s.params.beta;
        M1 = real_param("m1", 2.6, Some("kg"), Fixed, Range::POSITIVE, "Mass of pinion 1"),
            field |s| s.params.m[0];
        M2 = real_param("m2", 2.6, Some("kg"), Fixed, Range::POSITIVE, "Mass of pinion 2"),
            field |s| s.params.m[1];
        M3 = real_param("m3", 6.8, Some("kg"), Fixed, Range::POSITIVE, "Mass of the gear"),
            field |s| s.params.m[2];
        J1 = real_param("J1", 0.018, Some("kg.m2"), Fixed, Range::POSITIVE, "Polar moment of inertia of pinion 1"),
            field |s| s.params.j[0];
        J2 = real_param("J2", 0.018, Some("kg.m2"), Fixed, Range::POSITIVE, "Polar moment of inertia of pinion 2"),
            field |s| s.params.j[1];
        J3 = real_param("J3", 0.042, Some("kg.m2"), Fixed, Range::POSITIVE, "Polar moment of inertia of the gear"),
            field |s| s.params.j[2];
        Kb1 = real_param("kb1", 2.08e8, Some("N/m"), Fixed, Range::POSITIVE, "Bearing stiffness of pinion 1 (x, y, z)"),
            field |s| s.params.kb[0];
        Kb2 = real_param("kb2", 2.08e8, Some("N/m"), Fixed, Range::POSITIVE, "Bearing stiffness of pinion 2 (x, y, z)"),
            field |s| s.params.kb[1];
        Kb3 = real_param("kb3", 2.08e8, Some("N/m"), Fixed, Range::POSITIVE, "Bearing stiffness of the gear (x, y, z)"),
            field |s| s.params.kb[2];
        Km1 = real_param("km1", 1.21e9, Some("N/m"), Fixed, Range::POSITIVE, "Mean mesh stiffness of mesh 1-3"),
            field |s| s.params.km[0];
        Km2 = real_param("km2", 1.21e9, Some("N/m"), Fixed, Range::POSITIVE, "Mean mesh stiffness of mesh 2-3"),
            field |s| s.params.km[1];
        Bc = real_param("bc", 1e-4, Some("m"), Fixed, Range::POSITIVE, "Characteristic length b_c: the unit of b, En and the dimensionless deflections"),
            field |s| s.params.bc;
        XiB = real_param("xi_b", 0.01, None, Tunable, Range::NON_NEGATIVE, "Bearing damping ratio"),
            field |s| s.params.xi_b;
        Xi = real_param("xi", 0.01, None, Tunable, Range::NON_NEGATIVE, "Mesh damping ratio"),
            field |s| s.params.xi;
        Mk = real_param("mk", 0.08, None, Tunable, Range::UNIT, "Mesh stiffness variation amplitude, in [0, 1)"),
            field |s| s.params.mk;
        B = real_param("b", 0.093, None, Tunable, Range::NON_NEGATIVE, "Half backlash, in units of bc"),
            field |s| s.params.b;
        En = real_param("En", 0.3, None, Tunable, Range::NON_NEGATIVE, "Transmission error amplitude, in units of bc"),
            field |s| s.params.en;
        Omega = real_param("omega", 1.0, None, Tunable, Range { min: crate::variables::Bound::Exclusive(0.0), max: crate::variables::Bound::Inclusive(1e3) }, "Dimensionless mesh frequency omega = Omega/omega_n (time excitation; initial gear speed in angle excitation)"),
            field |s| s.params.omega;
        Psi1 = real_param("psi1", 0.0, Some("rad"), Tunable, PHASE, "Initial mesh phasing of mesh 1-3"),
            field |s| s.params.psi[0];
        Psi2 = real_param("psi2", 0.0, Some("rad"), Tunable, PHASE, "Initial mesh phasing of mesh 2-3"),
            field |s| s.params.psi[1];
        Excitation = int_param("excitation", 1, 1, 2, "Mesh phase: 1 time excitation (phi' = Omega), 2 angle excitation (phi = z3 theta3)"),
            field |s| s.params.excitation;
    }
    @ 40 {
        T1 = real_input("T1", TORQUE_T0, Some("N.m"), "Drive torque on pinion 1"),
            field |s| s.loads.t1;
        T2 = real_input("T2", TORQUE_T0, Some("N.m"), "Drive torque on pinion 2"),
            field |s| s.loads.t2;
        TL = real_input("TL", TL_BALANCED, Some("N.m"), "Load torque on the gear (balanced: (T1 + T2) r3 / r1)"),
            field |s| s.loads.tl;
    }
    numerics @ 27 {
        lyapunov_d0: "Separation L0 of the two-trajectory method (22 dimensionless states)",
        record_poincare: "Record one Poincare sample per mesh period (phi = 0 mod 2 pi) into the poincare_* outputs; a communication step is then cut at each sample instant",
    };
    @ 34 {
        EnergyBalance = bool_param("energy_balance", false, "Integrate the energy dissipated by damping and the work of the mesh excitation with the state (outputs dissipated_energy, excitation_work); not together with lyapunov > 0"),
            field |s| s.numerics.integrals;
    }
    @ 36 {
        Monodromy = crate::variables::tunable(bool_param("monodromy", false, "Integrate the variational equations of the 22 oscillatory states over each doStep: the monodromy matrix of the step into monodromy[i,j] and, with monodromy_parameter, the parameter derivative into parameter_derivative[i]; time excitation only, not with lyapunov > 0, energy_balance or an ensemble; tunable")),
            field |s| s.numerics.monodromy;
        MonodromyParameter = crate::variables::tunable(int_param("monodromy_parameter", 0, 0, 99, "0, or the value reference of the tunable Real parameter or Real input p (omega, En, b, xi, mk, xi_b, psi1, psi2, T1, T2, TL) of parameter_derivative[i] = d state[i](end)/d p; tunable")),
            field |s| s.numerics.monodromy_parameter;
    }
    @ 35 {
        EnsembleSize = int_param("ensemble_size", 1, 1, members::MAX_MEMBERS as i32, "Members integrated in lockstep, each with its own values of the variables member_vr[j] names (member_value[k,j]) and its own ensemble_* outputs; the scalar outputs are member 1's. With 1 and no slot used, a single trajectory"),
            field |s| s.ensemble_size;
    }
    @ 44 {
        MemberVr1 = int_param("member_vr[1]", 0, 0, 99, "Override slot 1: 0 unused, or the value reference of a Real parameter or input (not tolerance, lyapunov_d0) that takes the value member_value[k,1] in member k"),
            field |s| s.member_vr[0];
        MemberVr2 = int_param("member_vr[2]", 0, 0, 99, "Override slot 2 (see member_vr[1])"),
            field |s| s.member_vr[1];
        MemberVr3 = int_param("member_vr[3]", 0, 0, 99, "Override slot 3 (see member_vr[1])"),
            field |s| s.member_vr[2];
        MemberVr4 = int_param("member_vr[4]", 0, 0, 99, "Override slot 4 (see member_vr[1])"),
            field |s| s.member_vr[3];
    }
    @ 50 {
        Delta13 = real_output("delta13", Some(0.0), None, "Dimensionless deflection of mesh 1-3 along its line of action, delta13/bc"),
            get |s| s.engine.z[state::D13], field |s| s.start[state::D13];
    }
    @ 52 {
        Delta23 = real_output("delta23", Some(0.0), None, "Dimensionless deflection of mesh 2-3, delta23/bc"),
            get |s| s.engine.z[state::D23], field |s| s.start[state::D23];
    }
    @ 51 {
        Delta13Rate = real_output("delta13_rate", Some(0.0), None, "d(delta13)/d(tau), tau = omega_n t"),
            get |s| s.engine.z[state::D13_RATE], field |s| s.start[state::D13_RATE];
    }
    @ 53 {
        Delta23Rate = real_output("delta23_rate", Some(0.0), None, "d(delta23)/d(tau)"),
            get |s| s.engine.z[state::D23_RATE], field |s| s.start[state::D23_RATE];
        #[checked] F13 = real_output("F13", None, Some("N"), "Mesh force of mesh 1-3"),
            snap |p| p.force[0];
        #[checked] F23 = real_output("F23", None, Some("N"), "Mesh force of mesh 2-3"),
            snap |p| p.force[1];
        Contact13 = int_output("contact13", "Contact state of mesh 1-3: +1 drive side, 0 in the backlash gap, -1 back side"),
            snap |p| p.contact[0];
        Contact23 = int_output("contact23", "Contact state of mesh 2-3: +1 drive side, 0 in the backlash gap, -1 back side"),
            snap |p| p.contact[1];
        #[checked] W1 = shown_in(real_output("w1", None, Some("rad/s"), "Angular speed of pinion 1"), "rpm"),
            snap |p| p.w[0];
        #[checked] W2 = shown_in(real_output("w2", None, Some("rad/s"), "Angular speed of pinion 2"), "rpm"),
            snap |p| p.w[1];
        #[checked] W3 = shown_in(real_output("w3", None, Some("rad/s"), "Angular speed of the gear"), "rpm"),
            snap |p| p.w[2];
        Theta3 = real_output("theta3", None, Some("rad"), "Rotation angle of the gear"),
            get |s| s.engine.z[state::THETA3];
        Phase = real_output("phase", None, Some("rad"), "Mesh phase phi, in [0, 2 pi); the mesh phases are phi + psi_k"),
            get |s| crate::model::wrap_tau(s.engine.z[state::PHI]);
        #[checked] X1 = real_output("x1", None, Some("m"), "Bearing translation x of pinion 1"),
            snap |p| p.translations[0];
        #[checked] Y1 = real_output("y1", None, Some("m"), "Bearing translation y of pinion 1"),
            snap |p| p.translations[1];
        #[checked] Zb1 = real_output("zb1", None, Some("m"), "Bearing translation z of pinion 1 (zb: z1 is the tooth count)"),
            snap |p| p.translations[2];
        #[checked] X2 = real_output("x2", None, Some("m"), "Bearing translation x of pinion 2"),
            snap |p| p.translations[3];
        #[checked] Y2 = real_output("y2", None, Some("m"), "Bearing translation y of pinion 2"),
            snap |p| p.translations[4];
        #[checked] Zb2 = real_output("zb2", None, Some("m"), "Bearing translation z of pinion 2"),
            snap |p| p.translations[5];
        #[checked] X3 = real_output("x3", None, Some("m"), "Bearing translation x of the gear"),
            snap |p| p.translations[6];
        #[checked] Y3 = real_output("y3", None, Some("m"), "Bearing translation y of the gear"),
            snap |p| p.translations[7];
        #[checked] Zb3 = real_output("zb3", None, Some("m"), "Bearing translation z of the gear (zb: z3 is the tooth count)"),
            snap |p| p.translations[8];
        LyapunovSum = real_output("lyapunov_sum", None, None, "Running sum of ln(L_i/L0) of the largest-Lyapunov-exponent estimate"),
            get |s| s.engine.lyapunov_sum_now(s.numerics.method());
        LyapunovTime = real_output("lyapunov_time", None, None, "Dimensionless time tau covered by lyapunov_sum; lambda1 = d(sum)/d(time) per unit tau"),
            get |s| s.engine.lyapunov_time;
        PoincareCount = int_output("poincare_count", "Poincare samples taken in the last doStep (the last 128 of them are in the poincare_* outputs, oldest first)"),
            get |s| i32::try_from(s.engine.samples_taken).unwrap_or(i32::MAX);
    }
    @ 80 {
        OmegaN = calc_param("omega_n", Some("rad/s"), Fixed, "Natural frequency omega_n = sqrt(km1 (1/M1 + 1/M3)), M_i = J_i/r_i^2"),
            get |s| s.model.derived.omega_n;
        MeshPeriod = calc_param("mesh_period", Some("s"), Tunable, "One mesh period 2 pi/(omega omega_n)"),
            get |s| s.model.derived.mesh_period(&s.model.params);
        R1 = calc_param("r1", Some("m"), Fixed, "Pitch radius of the pinions"),
            get |s| s.model.derived.r[0];
        R3 = calc_param("r3", Some("m"), Fixed, "Pitch radius of the gear"),
            get |s| s.model.derived.r[2];
        A1 = calc_param("a1", None, Fixed, "Direction coefficient a1 (paper eq. 4)"),
            get |s| s.model.derived.a[0];
        A2 = calc_param("a2", None, Fixed, "Direction coefficient a2"),
            get |s| s.model.derived.a[1];
        A3 = calc_param("a3", None, Fixed, "Direction coefficient a3"),
            get |s| s.model.derived.a[2];
        A4 = calc_param("a4", None, Fixed, "Direction coefficient a4"),
            get |s| s.model.derived.a[3];
        A5 = calc_param("a5", None, Fixed, "Direction coefficient a5"),
            get |s| s.model.derived.a[4];
        Theta1 = real_output("theta1", None, Some("rad"), "Rotation angle of pinion 1 (from the deflection: (delta13 - u13.zeta + e1)/(a3 r1) + (r3/r1) theta3)"),
            snap |p| p.theta[0];
        Theta2 = real_output("theta2", None, Some("rad"), "Rotation angle of pinion 2"),
            snap |p| p.theta[1];
        MeshFrequency = real_output("mesh_frequency", None, Some("rad/s"), "Mesh frequency: rate of the mesh phase phi (omega omega_n in time excitation, z3 w3 in angle excitation)"),
            snap |p| p.mesh_frequency;
        Energy = real_output("energy", None, Some("J"), "Mechanical energy: kinetic energy of the rotations and bearing translations, bearing and mesh spring energy (1/2 k_k(t) f(delta_k)^2)"),
            snap |p| p.energy;
        DissipatedEnergy = real_output("dissipated_energy", None, Some("J"), "Energy dissipated by bearing and mesh damping since initialization (with energy_balance; else 0)"),
            get |s| s.integral(integral::DISSIPATED);
        ExcitationWork = real_output("excitation_work", None, Some("J"), "Work of the mesh stiffness variation and transmission error on the meshes since initialization, integral of sum_k (1/2 dk_k/dt f(delta_k)^2 - F_k de_k/dt) dt (with energy_balance; else 0)"),
            get |s| s.integral(integral::EXCITATION);
    }
    // The 22 oscillatory states by number, in the order of `crate::model::state`: one
    // settable start vector for shooting. `state[10]`, `state[11]`, `state[21]` and
    // `state[22]` share their start value (one field) with delta13, delta23, delta13_rate
    // and delta23_rate: two names of one value, so a set of either is never in conflict.
    @ 10001 {
        State1 = real_output("state[1]", Some(0.0), None, "Oscillatory state 1: bearing translation x of pinion 1 in units of bc; its start value may be set before initialization"),
            get |s| s.engine.z[0], field |s| s.start[0];
        State2 = real_output("state[2]", Some(0.0), None, "Oscillatory state 2: bearing translation y of pinion 1 in units of bc; its start value may be set before initialization"),
            get |s| s.engine.z[1], field |s| s.start[1];
        State3 = real_output("state[3]", Some(0.0), None, "Oscillatory state 3: bearing translation z of pinion 1 in units of bc; its start value may be set before initialization"),
            get |s| s.engine.z[2], field |s| s.start[2];
        State4 = real_output("state[4]", Some(0.0), None, "Oscillatory state 4: bearing translation x of pinion 2 in units of bc; its start value may be set before initialization"),
            get |s| s.engine.z[3], field |s| s.start[3];
        State5 = real_output("state[5]", Some(0.0), None, "Oscillatory state 5: bearing translation y of pinion 2 in units of bc; its start value may be set before initialization"),
            get |s| s.engine.z[4], field |s| s.start[4];
        State6 = real_output("state[6]", Some(0.0), None, "Oscillatory state 6: bearing translation z of pinion 2 in units of bc; its start value may be set before initialization"),
            get |s| s.engine.z[5], field |s| s.start[5];
        State7 = real_output("state[7]", Some(0.0), None, "Oscillatory state 7: bearing translation x of the gear in units of bc; its start value may be set before initialization"),
            get |s| s.engine.z[6], field |s| s.start[6];
        State8 = real_output("state[8]", Some(0.0), None, "Oscillatory state 8: bearing translation y of the gear in units of bc; its start value may be set before initialization"),
            get |s| s.engine.z[7], field |s| s.start[7];
        State9 = real_output("state[9]", Some(0.0), None, "Oscillatory state 9: bearing translation z of the gear in units of bc; its start value may be set before initialization"),
            get |s| s.engine.z[8], field |s| s.start[8];
        State10 = real_output("state[10]", Some(0.0), None, "Oscillatory state 10: delta13/bc (the same value as delta13; setting either sets both); its start value may be set before initialization"),
            get |s| s.engine.z[9], field |s| s.start[9];
        State11 = real_output("state[11]", Some(0.0), None, "Oscillatory state 11: delta23/bc (the same value as delta23; setting either sets both); its start value may be set before initialization"),
            get |s| s.engine.z[10], field |s| s.start[10];
        State12 = real_output("state[12]", Some(0.0), None, "Oscillatory state 12: d(state[1])/d(tau); its start value may be set before initialization"),
            get |s| s.engine.z[11], field |s| s.start[11];
        State13 = real_output("state[13]", Some(0.0), None, "Oscillatory state 13: d(state[2])/d(tau); its start value may be set before initialization"),
            get |s| s.engine.z[12], field |s| s.start[12];
        State14 = real_output("state[14]", Some(0.0), None, "Oscillatory state 14: d(state[3])/d(tau); its start value may be set before initialization"),
            get |s| s.engine.z[13], field |s| s.start[13];
        State15 = real_output("state[15]", Some(0.0), None, "Oscillatory state 15: d(state[4])/d(tau); its start value may be set before initialization"),
            get |s| s.engine.z[14], field |s| s.start[14];
        State16 = real_output("state[16]", Some(0.0), None, "Oscillatory state 16: d(state[5])/d(tau); its start value may be set before initialization"),
            get |s| s.engine.z[15], field |s| s.start[15];
        State17 = real_output("state[17]", Some(0.0), None, "Oscillatory state 17: d(state[6])/d(tau); its start value may be set before initialization"),
            get |s| s.engine.z[16], field |s| s.start[16];
        State18 = real_output("state[18]", Some(0.0), None, "Oscillatory state 18: d(state[7])/d(tau); its start value may be set before initialization"),
            get |s| s.engine.z[17], field |s| s.start[17];
        State19 = real_output("state[19]", Some(0.0), None, "Oscillatory state 19: d(state[8])/d(tau); its start value may be set before initialization"),
            get |s| s.engine.z[18], field |s| s.start[18];
        State20 = real_output("state[20]", Some(0.0), None, "Oscillatory state 20: d(state[9])/d(tau); its start value may be set before initialization"),
            get |s| s.engine.z[19], field |s| s.start[19];
        State21 = real_output("state[21]", Some(0.0), None, "Oscillatory state 21: d(delta13)/d(tau) (the same value as delta13_rate; setting either sets both); its start value may be set before initialization"),
            get |s| s.engine.z[20], field |s| s.start[20];
        State22 = real_output("state[22]", Some(0.0), None, "Oscillatory state 22: d(delta23)/d(tau) (the same value as delta23_rate; setting either sets both); its start value may be set before initialization"),
            get |s| s.engine.z[21], field |s| s.start[21];
    }
    // Model Exchange: the continuous states that are not variables above (the state vector
    // is the engine's: X (state[1..9]), delta13, delta23, the rates of X (state[12..20]),
    // delta13_rate, delta23_rate, theta3, theta3_rate, phi) and the derivative of every state,
    // in the order of the state vector.
    @ 300 {
        Theta3Rate = real_output("theta3_rate", None, Some("rad"), "Continuous state d(theta3)/d(tau) = w3/omega_n"),
            get |s| s.engine.z[state::THETA3_RATE];
        Phi = real_output("phi", None, Some("rad"), "Continuous state: the mesh phase phi; in Co-Simulation kept in [0, 2 pi) (= phase), in Model Exchange integrated by the importer without wrapping (phase is phi mod 2 pi)"),
            get |s| s.engine.z[state::PHI];
    }
    @ 330 {
        DerXX1 = derivative("der(state[1])", GearVar::State1 as u32, Some("1/s"), "Time derivative of state[1]"),
            get |s| s.derivative(state::X);
        DerXY1 = derivative("der(state[2])", GearVar::State2 as u32, Some("1/s"), "Time derivative of state[2]"),
            get |s| s.derivative(state::X + 1);
        DerXZb1 = derivative("der(state[3])", GearVar::State3 as u32, Some("1/s"), "Time derivative of state[3]"),
            get |s| s.derivative(state::X + 2);
        DerXX2 = derivative("der(state[4])", GearVar::State4 as u32, Some("1/s"), "Time derivative of state[4]"),
            get |s| s.derivative(state::X + 3);
        DerXY2 = derivative("der(state[5])", GearVar::State5 as u32, Some("1/s"), "Time derivative of state[5]"),
            get |s| s.derivative(state::X + 4);
        DerXZb2 = derivative("der(state[6])", GearVar::State6 as u32, Some("1/s"), "Time derivative of state[6]"),
            get |s| s.derivative(state::X + 5);
        DerXX3 = derivative("der(state[7])", GearVar::State7 as u32, Some("1/s"), "Time derivative of state[7]"),
            get |s| s.derivative(state::X + 6);
        DerXY3 = derivative("der(state[8])", GearVar::State8 as u32, Some("1/s"), "Time derivative of state[8]"),
            get |s| s.derivative(state::X + 7);
        DerXZb3 = derivative("der(state[9])", GearVar::State9 as u32, Some("1/s"), "Time derivative of state[9]"),
            get |s| s.derivative(state::X + 8);
        DerDelta13 = derivative("der(delta13)", GearVar::Delta13 as u32, Some("1/s"), "Time derivative of delta13 (omega_n delta13_rate)"),
            get |s| s.derivative(state::D13);
        DerDelta23 = derivative("der(delta23)", GearVar::Delta23 as u32, Some("1/s"), "Time derivative of delta23 (omega_n delta23_rate)"),
            get |s| s.derivative(state::D23);
        DerXX1Rate = derivative("der(state[12])", GearVar::State12 as u32, Some("1/s"), "Time derivative of state[12]"),
            get |s| s.derivative(state::X_RATE);
        DerXY1Rate = derivative("der(state[13])", GearVar::State13 as u32, Some("1/s"), "Time derivative of state[13]"),
            get |s| s.derivative(state::X_RATE + 1);
        DerXZb1Rate = derivative("der(state[14])", GearVar::State14 as u32, Some("1/s"), "Time derivative of state[14]"),
            get |s| s.derivative(state::X_RATE + 2);
        DerXX2Rate = derivative("der(state[15])", GearVar::State15 as u32, Some("1/s"), "Time derivative of state[15]"),
            get |s| s.derivative(state::X_RATE + 3);
        DerXY2Rate = derivative("der(state[16])", GearVar::State16 as u32, Some("1/s"), "Time derivative of state[16]"),
            get |s| s.derivative(state::X_RATE + 4);
        DerXZb2Rate = derivative("der(state[17])", GearVar::State17 as u32, Some("1/s"), "Time derivative of state[17]"),
            get |s| s.derivative(state::X_RATE + 5);
        DerXX3Rate = derivative("der(state[18])", GearVar::State18 as u32, Some("1/s"), "Time derivative of state[18]"),
            get |s| s.derivative(state::X_RATE + 6);
        DerXY3Rate = derivative("der(state[19])", GearVar::State19 as u32, Some("1/s"), "Time derivative of state[19]"),
            get |s| s.derivative(state::X_RATE + 7);
        DerXZb3Rate = derivative("der(state[20])", GearVar::State20 as u32, Some("1/s"), "Time derivative of state[20]"),
            get |s| s.derivative(state::X_RATE + 8);
        DerDelta13Rate = derivative("der(delta13_rate)", GearVar::Delta13Rate as u32, Some("1/s"), "Time derivative of delta13_rate"),
            get |s| s.derivative(state::D13_RATE);
        DerDelta23Rate = derivative("der(delta23_rate)", GearVar::Delta23Rate as u32, Some("1/s"), "Time derivative of delta23_rate"),
            get |s| s.derivative(state::D23_RATE);
        DerTheta3 = derivative("der(theta3)", GearVar::Theta3 as u32, Some("rad/s"), "Time derivative of theta3 (= w3)"),
            get |s| s.derivative(state::THETA3);
        DerTheta3Rate = derivative("der(theta3_rate)", GearVar::Theta3Rate as u32, Some("rad/s"), "Time derivative of theta3_rate"),
            get |s| s.derivative(state::THETA3_RATE);
        DerPhi = derivative("der(phi)", GearVar::Phi as u32, Some("rad/s"), "Time derivative of phi (= mesh_frequency)"),
            get |s| s.derivative(state::PHI);
    }
    // Whether the instance is one of Model Exchange (saved, so a restored state keeps it).
    state |s| s.model_exchange;
    recorder |s| s.engine, @ 1001, names RECORDER_NAMES, descriptions [
        "delta13 at Poincare sample k of the last doStep (k <= poincare_count)",
        "delta13_rate at Poincare sample k of the last doStep",
        "delta23 at Poincare sample k of the last doStep",
        "delta23_rate at Poincare sample k of the last doStep",
    ];
}

seq!(K in 1..=128 {
    /// Names of the recorder outputs: Δ13, Δ13′, Δ23, Δ23′ of each Poincaré sample.
    const RECORDER_NAMES: [[&str; RECORDER_CAPACITY]; SAMPLE_WIDTH] = [
        [#(concat!("poincare_delta13[", K, "]"),)*],
        [#(concat!("poincare_delta13_rate[", K, "]"),)*],
        [#(concat!("poincare_delta23[", K, "]"),)*],
        [#(concat!("poincare_delta23_rate[", K, "]"),)*],
    ];
});

seq!(I in 1..=22 {
    /// Names of the monodromy matrix's outputs.
    const MONODROMY_NAMES: [[&str; NX]; NX] = [
        #(seq!(J in 1..=22 { [#(concat!("monodromy[", I, ",", J, "]"),)*] }),)*
    ];
    /// Names of the parameter derivative's outputs.
    const DERIVATIVE_NAMES: [&str; NX] = [#(concat!("parameter_derivative[", I, "]"),)*];
    /// Names of the Lyapunov spectrum's running sums.
    const SPECTRUM_NAMES: [&str; NX] = [#(concat!("lyapunov_spectrum_sum[", I, "]"),)*];
});

const VARIATIONAL_LEN: usize = crate::variational::table_len(NX);

/// Every CombiningGear variable: the table's, the ensemble's, the variational outputs.
static GEAR_TABLE: [Variable;
    GearVar::COUNT + RECORDER_LEN + members::ENSEMBLE_LEN + VARIATIONAL_LEN] =
    crate::variables::sorted_by_vr(crate::variables::concat_tables(
        &crate::variables::concat_tables::<
            { GearVar::COUNT + RECORDER_LEN },
            { members::ENSEMBLE_LEN },
            { GearVar::COUNT + RECORDER_LEN + members::ENSEMBLE_LEN },
        >(&TABLE, &members::ensemble_table()),
        &crate::variational::output_table::<NX, VARIATIONAL_LEN>(
            &MONODROMY_NAMES,
            &DERIVATIVE_NAMES,
            &SPECTRUM_NAMES,
        ),
    ));

/// Every CombiningGear variable, in ModelVariables order (ascending value references).
pub static GEAR_VARIABLES: &[Variable] = &GEAR_TABLE;

/// The CombiningGear model description.
pub static GEAR_INFO: ModelInfo = ModelInfo {
    identifier: "CombiningGear",
    description: "Nonlinear dynamics of a combining spiral gear transmission: two pinions driving one gear, with backlash, time-varying mesh stiffness and transmission error (12 DOF, reduced form), Gill Runge-Kutta integration",
    variables: GEAR_VARIABLES,
    // 300 mesh periods at the defaults, communicated once per mesh period (checked by a
    // unit test against the model's own mesh period).
    default_experiment: (0.0, 0.097_862_724_834_361_33, 3.262_090_827_812_044e-4),
    event_indicators: me::EVENT_INDICATORS,
    model_exchange: true,
};

/// The CombiningGear slave.
#[derive(Debug, Clone)]
pub struct GearSlave {
    params: GearParameters,
    loads: Loads,
    numerics: Numerics,
    /// Start values of the 22 oscillatory states (dimensionless, in the order of
    /// [`crate::model::state`]): `state[i]` is `start[i - 1]`, and `delta13`,
    /// `delta13_rate`, `delta23`, `delta23_rate` name four of them too.
    start: [f64; NX],
    /// Reference state (dimensionless; see [`crate::model::state`]), perturbation,
    /// Lyapunov sums, stepper and recorder.
    engine: Engine<NY, NA>,
    /// The model with coefficients for the current parameters.
    model: ReducedGear,
    initialized: bool,
    /// Members (1 … [`members::MAX_MEMBERS`]).
    ensemble_size: i32,
    /// Value references the override slots name (0 unused).
    member_vr: [i32; members::SLOTS],
    /// Each member's value of each slot's variable.
    member_value: [[f64; members::SLOTS]; members::MAX_MEMBERS],
    /// The members, in ensemble mode (member 1's engine is also `engine`).
    ensemble: Option<Ensemble>,
    /// Warnings of the last step, to be logged once.
    warnings: Vec<String>,
    /// A Model Exchange instance: the importer integrates the state ([`crate::me`]).
    model_exchange: bool,
}

impl Default for GearSlave {
    fn default() -> Self {
        Self::new()
    }
}

impl Dynamics<NY, NA> for ReducedGear {
    type Pair<'a> = PairSystem<'a>;
    type Tangent<'a> = TangentSystem<'a>;
    type Integrals<'a> = IntegralSystem<'a>;

    fn pair(&self) -> PairSystem<'_> {
        PairSystem(self)
    }

    fn tangent(&self) -> TangentSystem<'_> {
        TangentSystem(self)
    }

    fn integrals(&self) -> IntegralSystem<'_> {
        IntegralSystem::new(self)
    }

    fn normalize(&self, y: &mut [f64]) {
        ReducedGear::wrap_phase(y);
    }

    fn sample_rate(&self) -> f64 {
        self.params.omega
    }

    fn sample(&self, y: &[f64]) -> [f64; SAMPLE_WIDTH] {
        [
            y[state::D13],
            y[state::D13_RATE],
            y[state::D23],
            y[state::D23_RATE],
        ]
    }

    fn advance_variational(
        &self,
        integrator: &mut Integrator,
        y: &mut [f64; NY],
        block: &mut [f64],
        sensitivity: Option<&Sensitivity<Self>>,
        span: f64,
        settings: &SolverSettings,
        observe: &mut dyn FnMut(&mut [f64], f64),
    ) -> Result<(), SolverError> {
        let sys = GearVariational {
            gear: self,
            sensitivity,
        };
        advance_block::<NY, GEAR_NV, _>(
            &sys,
            integrator,
            y,
            block,
            span,
            settings,
            ReducedGear::wrap_phase,
            observe,
        )
    }
}

/// Dimensionless states beyond this magnitude count as a diverged trajectory.
pub(crate) const DIVERGENCE_LIMIT: f64 = 1e8;

impl GearSlave {
    /// A slave with the start values of the table.
    pub fn new() -> Self {
        // Every field below that is a variable takes its start value from the table.
        let params = GearParameters {
            z1: 0,
            z3: 0,
            mn: 0.0,
            alpha_n: 0.0,
            beta: 0.0,
            m: [0.0; 3],
            j: [0.0; 3],
            kb: [0.0; 3],
            km: [0.0; 2],
            bc: 0.0,
            xi_b: 0.0,
            xi: 0.0,
            mk: 0.0,
            b: 0.0,
            en: 0.0,
            omega: 0.0,
            psi: [0.0; 2],
            excitation: Excitation::Time,
        };
        let loads = Loads {
            t1: 0.0,
            t2: 0.0,
            tl: 0.0,
        };
        let model = ReducedGear::new(params, loads);
        let engine = Engine::new(&[0.0; NY], None, 0.0);
        let mut s = Self {
            params,
            loads,
            numerics: Numerics::default(),
            start: [0.0; NX],
            engine,
            model,
            initialized: false,
            ensemble_size: 0,
            member_vr: [0; members::SLOTS],
            member_value: [[0.0; members::SLOTS]; members::MAX_MEMBERS],
            ensemble: None,
            warnings: Vec::new(),
            model_exchange: false,
        };
        GearVar::apply_starts(&mut s);
        s.rebuild();
        s.start_state();
        s
    }

    /// The model's outputs at the current state.
    fn snapshot(&self) -> Snapshot {
        self.model.snapshot(&self.state())
    }

    /// The model of member 1 (in a single run, of the parameters and torques).
    fn rebuild(&mut self) {
        self.model = self.member_model(0);
    }

    /// The model as currently parameterised.
    pub fn model(&self) -> &ReducedGear {
        &self.model
    }

    /// Current dimensionless state.
    pub fn state(&self) -> [f64; NY] {
        self.engine.state()
    }

    /// The integrator's counters.
    pub fn stats(&self) -> crate::solver::Stats {
        self.engine.integrator.stats
    }

    fn y(&self) -> &[f64] {
        &self.engine.z[..NY]
    }

    fn start_state(&mut self) {
        let y0 = self.model.start_state(&self.start);
        self.engine = Engine::new(&y0, self.numerics.method(), self.numerics.d0);
        self.ensemble = self.start_ensemble();
    }

    /// Dimensionless mesh frequency the substeps must resolve: ω, or in angle excitation
    /// the faster of ω and the gear's current z₃ θ₃′.
    fn mesh_rate(&self) -> f64 {
        match self.params.excitation {
            Excitation::Time => self.params.omega,
            Excitation::Angle => self
                .params
                .omega
                .max(f64::from(self.params.z3) * self.y()[state::THETA3_RATE].abs()),
        }
    }

    /// The models at the parameter `monodromy_parameter` names moved by ±ε, ε =
    /// [`SENSITIVITY_STEP`] · max(|p|, 1), when the parameter derivative is asked for.
    fn sensitivity(&self) -> Option<Sensitivity<ReducedGear>> {
        let vr = u32::try_from(self.numerics.monodromy_parameter).ok()?;
        if !self.numerics.monodromy || vr == 0 {
            return None;
        }
        let p = self.get_real(vr);
        let eps = SENSITIVITY_STEP * p.abs().max(1.0);
        let at = |x: f64| {
            let mut t = self.clone();
            GearVar::write_real(&mut t, vr, x);
            ReducedGear::new(t.params, t.loads)
        };
        Some(Sensitivity {
            plus: at(p + eps),
            minus: at(p - eps),
            width: (p + eps) - (p - eps),
        })
    }

    /// The variational settings are ones this model can integrate (see
    /// [`crate::variational::check_settings`]); none in an ensemble.
    fn check_variational(&self, numerics: &Numerics) -> Result<(), String> {
        if self.ensemble_mode() && numerics.variational() {
            return Err(format!(
                "monodromy = {} and lyapunov = {} are not available with ensemble_size = {} (or override slots in use): allowed monodromy = false, lyapunov 0 to 2",
                numerics.monodromy, numerics.lyapunov, self.ensemble_size
            ));
        }
        numerics.check_companion("energy_balance")?;
        crate::variational::check_settings(
            &GEAR_INFO,
            numerics,
            self.params.excitation == Excitation::Angle,
        )
    }

    /// Running integral `k` of [`integral`] `[J]`: 0 unless the engine carries them.
    fn integral(&self, k: usize) -> f64 {
        match self.numerics.companion() {
            Some(crate::engine::Companion::Integrals) => self.engine.z[NY + k],
            _ => 0.0,
        }
    }

    /// Solver settings for the current parameters and state (dimensionless time).
    pub fn settings(&self) -> SolverSettings {
        self.numerics.settings(self.mesh_rate())
    }
}

impl Slave for GearSlave {
    fn info(&self) -> &'static ModelInfo {
        &GEAR_INFO
    }

    fn get_real(&self, vr: u32) -> f64 {
        if let Some(v) = MemberVar::from_vr(vr) {
            return self.member_real(v);
        }
        crate::variational::output(self.engine.variational.as_deref(), NX, vr)
            .unwrap_or_else(|| GearVar::read_real(self, vr))
    }

    fn get_integer(&self, vr: u32) -> i32 {
        match MemberVar::from_vr(vr) {
            Some(v) => self.member_integer(v),
            None => GearVar::read_integer(self, vr),
        }
    }

    fn set_real(&mut self, vr: u32, value: f64) {
        if let Some(MemberVar::Value(k, j)) = MemberVar::from_vr(vr) {
            self.member_value[k][j] = value;
            self.after_set(vr);
        } else if GearVar::write_real(self, vr, value) {
            self.after_set(vr);
        }
    }

    /// After a set: rebuild coefficients; before initialisation also the start state, so
    /// outputs read in initialisation mode reflect the values set; a running ensemble takes
    /// a new `lyapunov` setting and its members' models follow the parameters.
    fn after_set(&mut self, vr: u32) {
        if vr == GearVar::Lyapunov as u32 && self.initialized {
            if let Some(e) = self.ensemble.as_mut() {
                e.set_lyapunov(self.numerics.lyapunov);
            }
        }
        self.rebuild();
        if !self.initialized {
            self.start_state();
        } else {
            self.rebuild_members();
        }
    }

    fn check_set(&self, vr: u32, value: f64) -> Result<(), String> {
        if vr == GearVar::MonodromyParameter as u32 {
            crate::variational::check_parameter(&GEAR_INFO, value as i32)?;
        }
        if self.model_exchange {
            self.check_model_exchange_set(vr, value)?;
        }
        if self.initialized {
            let mut n = self.numerics;
            if vr == GearVar::Lyapunov as u32 {
                n.lyapunov = value as i32;
            } else if vr == GearVar::Monodromy as u32 {
                n.monodromy = value != 0.0;
            }
            if n != self.numerics {
                self.check_variational(&n)?;
            }
        }
        self.check_member_set(vr, value)
    }

    fn initialize(&mut self) -> Result<(), SlaveError> {
        self.check_variational(&self.numerics)
            .map_err(SlaveError::Inconsistent)?;
        self.check_ensemble().map_err(SlaveError::Inconsistent)?;
        self.rebuild();
        let d = &self.model.derived;
        if !(d.omega_n.is_finite() && d.omega_n > 0.0) {
            return Err(SlaveError::Inconsistent(format!(
                "omega_n = {} is not a positive number",
                d.omega_n
            )));
        }
        self.start_state();
        self.initialized = true;
        Ok(())
    }

    fn check_step(&self, h: f64) -> Result<(), String> {
        if let Some(e) = &self.ensemble {
            for m in e.members().iter().filter(|m| m.failure.is_none()) {
                let p = &m.model.params;
                let rate = match p.excitation {
                    Excitation::Time => p.omega,
                    Excitation::Angle => p
                        .omega
                        .max(f64::from(p.z3) * m.engine.z[state::THETA3_RATE].abs()),
                };
                self.numerics
                    .check_step(h, h * m.model.derived.omega_n, rate)?;
            }
            return Ok(());
        }
        self.numerics
            .check_step(h, h * self.model.derived.omega_n, self.mesh_rate())
    }

    fn take_warnings(&mut self) -> Vec<String> {
        std::mem::take(&mut self.warnings)
    }

    fn do_step(&mut self, h: f64) -> Result<(), SlaveError> {
        self.warnings.clear();
        if let Some(e) = self.ensemble.as_mut() {
            let stopped: Vec<bool> = e.members().iter().map(|m| m.failure.is_some()).collect();
            e.step(h);
            for (k, m) in e.members().iter().enumerate() {
                if let (false, Some(f)) = (stopped[k], &m.failure) {
                    self.warnings.push(format!(
                        "ensemble member {} stopped (ensemble_status[{}] = 1; its outputs stay those before this step), the other members go on: {f}",
                        k + 1,
                        k + 1
                    ));
                }
            }
            self.engine = e.member(0).engine.clone();
            return Ok(());
        }
        let span = h * self.model.derived.omega_n;
        let rate = self.mesh_rate();
        let sensitivity = self.sensitivity();
        let model = &self.model;
        self.engine.step(
            model,
            span,
            &self.numerics,
            rate,
            DIVERGENCE_LIMIT,
            sensitivity.as_ref(),
            |y| snapshot_finite(model, y),
        )
    }

    fn encode(&self, out: &mut Vec<u8>) {
        let mut w = Writer::new(out);
        GearVar::encode_fields(self, &mut w);
        self.engine.encode(&mut w);
        w.bool(self.initialized);
        for values in &self.member_value {
            w.f64s(values);
        }
        w.bool(self.ensemble.is_some());
        if let Some(e) = &self.ensemble {
            w.u64(e.members().len() as u64);
            for m in e.members() {
                m.engine.encode(&mut w);
                w.bool(m.failure.is_some());
                if let Some(f) = &m.failure {
                    w.text(&f.to_string());
                }
            }
        }
        self.engine.encode_variational(&mut w);
    }

    fn decode(&mut self, bytes: &[u8]) -> Result<(), SlaveError> {
        let mut r = Reader::new(bytes);
        let mut s = self.clone();
        GearVar::decode_fields(&mut s, &mut r)?;
        s.engine = Engine::decode(&mut r)?;
        s.initialized = r.bool()?;
        for values in &mut s.member_value {
            r.f64s(values)?;
        }
        GearVar::check_fields(&s)?;
        for (j, &vr) in s.member_vr.iter().enumerate() {
            if vr != 0 && members::overridable(vr).is_none() {
                return Err(SlaveError::Decode(format!(
                    "{} = {vr} names no Real parameter or input",
                    members::slot_name(j)
                )));
            }
        }
        if s.member_value.iter().flatten().any(|x| !x.is_finite()) {
            return Err(SlaveError::Decode("a member value is not finite".into()));
        }
        s.rebuild();
        s.ensemble = if r.bool()? {
            let mut e = s.start_ensemble().ok_or_else(|| {
                SlaveError::Decode("an ensemble saved where the settings have none".into())
            })?;
            let n = r.u64()?;
            if n != e.members().len() as u64 {
                return Err(SlaveError::Decode(format!(
                    "{n} ensemble members saved, ensemble_size = {}",
                    s.ensemble_size
                )));
            }
            for k in 0..e.members().len() {
                let engine = Engine::decode(&mut r)?;
                engine.check_normalized(&e.member(k).model)?;
                let failure = if r.bool()? {
                    Some(SlaveError::Inconsistent(r.text()?))
                } else {
                    None
                };
                e.restore_member(k, engine, failure);
            }
            Some(e)
        } else {
            None
        };
        s.engine.decode_variational(&mut r)?;
        r.finish()?;
        if s.initialized && s.ensemble_mode() && s.ensemble.is_none() {
            return Err(SlaveError::Decode(
                "ensemble settings without the ensemble's members".into(),
            ));
        }
        if s.model_exchange {
            // The importer integrates the mesh phase without wrapping it; the settings must
            // still be ones Model Exchange accepts.
            crate::me::ModelExchange::check_model_exchange(&s).map_err(SlaveError::Decode)?;
        } else {
            s.engine.check_normalized(&s.model)?;
        }
        *self = s;
        Ok(())
    }

    fn initialized(&self) -> bool {
        self.initialized
    }

    fn model_exchange(&self) -> Option<&dyn crate::me::ModelExchange> {
        Some(self)
    }

    fn model_exchange_mut(&mut self) -> Option<&mut dyn crate::me::ModelExchange> {
        Some(self)
    }
}

/// The outputs computed from the reference state `y` (forces, speeds, translations) are
/// finite: the check a step's end state must pass, from the table's `#[checked]` rows
/// (shared by the slave and the ensemble's members).
pub(crate) fn snapshot_finite(model: &ReducedGear, y: &[f64; NY]) -> Result<(), String> {
    GearVar::check_step(&model.snapshot(y))
}

/// The excitation code of the FMI parameter `excitation`: 1 time, 2 angle.
impl Value for Excitation {
    const TYPE: VarType = VarType::Integer;
    fn real(self) -> f64 {
        f64::NAN
    }
    fn integer(self) -> i32 {
        match self {
            Excitation::Time => 1,
            Excitation::Angle => 2,
        }
    }
    fn boolean(self) -> bool {
        false
    }
    fn as_f64(self) -> f64 {
        f64::from(self.integer())
    }
    fn from_real(_: f64) -> Option<Self> {
        None
    }
    fn from_integer(v: i32) -> Option<Self> {
        match v {
            1 => Some(Excitation::Time),
            2 => Some(Excitation::Angle),
            _ => None,
        }
    }
    fn from_boolean(_: bool) -> Option<Self> {
        None
    }
}

/// Saved as its code.
impl Codec for Excitation {
    fn encode(&self, w: &mut Writer<'_>) {
        w.i32(self.integer());
    }
    fn decode(r: &mut Reader<'_>) -> Result<Self, SlaveError> {
        let e = r.i32()?;
        Excitation::from_integer(e).ok_or_else(|| SlaveError::Decode(format!("excitation {e}")))
    }
}

/// The paper's parameters: the start values of the table.
impl Default for GearParameters {
    fn default() -> Self {
        GearSlave::new().params
    }
}

/// The torques' start values of the table: T₀ = 400 N·m on each pinion and the balanced
/// load (T₁ + T₂) r₃/r₁.
impl Default for Loads {
    fn default() -> Self {
        GearSlave::new().loads
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::Derived;

    #[test]
    fn default_experiment_is_300_mesh_periods_of_one_period_steps() {
        let p = GearParameters::default();
        let period = Derived::new(&p).mesh_period(&p);
        let (start, stop, step) = GEAR_INFO.default_experiment;
        assert_eq!(start, 0.0);
        assert!(
            (step - period).abs() <= 1e-15 * period,
            "{step} vs {period}"
        );
        assert!((stop - 300.0 * period).abs() <= 1e-15 * stop, "{stop}");
    }

    fn slave(record: bool) -> GearSlave {
        let mut s = GearSlave::new();
        s.set_real(GearVar::En as u32, 1.0);
        s.set_boolean(GearVar::RecordPoincare as u32, record);
        s.initialize().expect("defaults initialise");
        s
    }

    fn sample(s: &GearSlave, k: u32) -> [f64; 4] {
        std::array::from_fn(|j| {
            s.get_real(GearVar::RECORDER_BASE + j as u32 * RECORDER_CAPACITY as u32 + k)
        })
    }

    #[test]
    fn recorder_samples_equal_one_step_per_period() {
        let mut rec = slave(true);
        let mut one = slave(false);
        let period = rec.get_real(GearVar::MeshPeriod as u32);
        rec.do_step(10.0 * period).expect("step");
        assert_eq!(rec.get_integer(GearVar::PoincareCount as u32), 10);
        for k in 0..10 {
            one.do_step(period).expect("step");
            let want = [
                GearVar::Delta13,
                GearVar::Delta13Rate,
                GearVar::Delta23,
                GearVar::Delta23Rate,
            ]
            .map(|v| one.get_real(v as u32));
            let got = sample(&rec, k);
            for j in 0..4 {
                assert!(
                    (got[j] - want[j]).abs() < 1e-12,
                    "sample {k} column {j}: {} vs {}",
                    got[j],
                    want[j]
                );
            }
        }
        // The last sample is the state at the end of the step; slots past the count are 0.
        assert_eq!(sample(&rec, 9)[0], rec.get_real(GearVar::Delta13 as u32));
        assert_eq!(sample(&rec, 10), [0.0; 4]);
    }

    #[test]
    fn recorder_keeps_the_last_capacity_samples_and_samples_mid_step() {
        let mut rec = slave(true);
        let period = rec.get_real(GearVar::MeshPeriod as u32);
        rec.do_step(300.0 * period).expect("step");
        assert_eq!(rec.get_integer(GearVar::PoincareCount as u32), 300);
        let last = sample(&rec, RECORDER_CAPACITY as u32 - 1);
        assert_eq!(last[0], rec.get_real(GearVar::Delta13 as u32));
        // Half a period: no sample; another half: one, at the period's end.
        rec.do_step(0.5 * period).expect("step");
        assert_eq!(rec.get_integer(GearVar::PoincareCount as u32), 0);
        rec.do_step(0.5 * period).expect("step");
        assert_eq!(rec.get_integer(GearVar::PoincareCount as u32), 1);
        assert_eq!(sample(&rec, 0)[0], rec.get_real(GearVar::Delta13 as u32));
        // One period from mid-period: a sample half-way (inside the step), none at the end.
        rec.do_step(0.5 * period).expect("step");
        rec.do_step(period).expect("step");
        assert_eq!(rec.get_integer(GearVar::PoincareCount as u32), 1);
        assert_ne!(sample(&rec, 0)[0], rec.get_real(GearVar::Delta13 as u32));
    }

    #[test]
    fn a_step_whose_outputs_overflow_fails_and_keeps_the_state() {
        let mut s = slave(false);
        let period = s.get_real(GearVar::MeshPeriod as u32);
        s.do_step(period).expect("an ordinary step");
        // A characteristic length and a stiffness ratio so large (each in range, and
        // accepted: at rest the forces are 0) that the force F23 computed from the finite
        // dimensionless state after one more period overflows.
        s.params.bc = 1e299;
        s.params.km[1] = 1e11;
        s.rebuild();
        let before = s.engine.clone();
        let err = s.do_step(period).expect_err("outputs overflow");
        assert!(err.to_string().contains("is not a finite number"), "{err}");
        assert_eq!(s.engine, before);
    }

    #[test]
    fn the_wrapped_phase_is_never_two_pi() {
        let mut y = [0.0; NY];
        y[crate::model::state::PHI] = -1e-17;
        ReducedGear::wrap_phase(&mut y);
        assert_eq!(y[crate::model::state::PHI], 0.0);
    }

    #[test]
    fn every_row_reads_its_type_and_has_a_field_exactly_when_settable() {
        crate::variables::check_table::<GearVar>();
    }

    #[test]
    fn a_saved_state_restores_bit_for_bit() {
        let mut a = slave(true);
        a.set_integer(GearVar::Lyapunov as u32, 1);
        a.do_step(3.0 * a.get_real(GearVar::MeshPeriod as u32))
            .expect("step");
        let mut bytes = Vec::new();
        a.encode(&mut bytes);
        let mut b = GearSlave::new();
        b.decode(&bytes).expect("decode");
        let mut again = Vec::new();
        b.encode(&mut again);
        assert_eq!(bytes, again);
    }

    /// trace J of the oscillatory field (the same in every contact mode and mesh phase:
    /// the damping acts at all times), by applying the tangent field to the unit vectors.
    fn trace_of_jacobian(model: &ReducedGear, slopes: [f64; 2], phi: f64) -> f64 {
        (0..NX)
            .map(|i| {
                let mut v = [0.0; NX];
                v[i] = 1.0;
                let mut dv = [0.0; NX];
                model.tangent(slopes, model.phases(phi), &v, &mut dv);
                dv[i]
            })
            .sum()
    }

    /// ln |det| of a square matrix in row-major order (Gaussian elimination, partial
    /// pivoting).
    fn ln_abs_det(m: &[f64], n: usize) -> f64 {
        let mut a: Vec<Vec<f64>> = (0..n).map(|i| m[i * n..(i + 1) * n].to_vec()).collect();
        let mut ln = 0.0;
        for c in 0..n {
            let p = (c..n)
                .max_by(|&x, &y| a[x][c].abs().total_cmp(&a[y][c].abs()))
                .expect("rows");
            a.swap(p, c);
            ln += a[c][c].abs().ln();
            for r in c + 1..n {
                let f = a[r][c] / a[c][c];
                #[allow(clippy::needless_range_loop)]
                // index form of the elimination / Gram-Schmidt
                for k in c..n {
                    a[r][k] -= f * a[c][k];
                }
            }
        }
        ln
    }

    #[test]
    fn liouville_det_of_the_monodromy_matrix_is_exp_of_the_integrated_trace() {
        let mut s = GearSlave::new();
        s.set_real(GearVar::En as u32, 1.0);
        s.set_boolean(GearVar::Monodromy as u32, true);
        s.initialize().expect("initialises");
        let tr = trace_of_jacobian(s.model(), [1.0, 1.0], 0.3);
        for (slopes, phi) in [([0.0, 0.0], 1.0), ([1.0, 0.0], 2.0), ([0.0, 1.0], 4.0)] {
            let t = trace_of_jacobian(s.model(), slopes, phi);
            assert!((t - tr).abs() < 1e-15 * tr.abs(), "trace {t} vs {tr}");
        }
        assert!(tr < 0.0);
        let period = s.get_real(GearVar::MeshPeriod as u32);
        let span = period * s.model().derived.omega_n;
        for _ in 0..5 {
            let crossings = s.stats().located_crossings;
            s.do_step(period).expect("step");
            let m: Vec<f64> = (0..(NX * NX) as u32)
                .map(|k| s.get_real(crate::variational::MONODROMY_BASE + k))
                .collect();
            let ln = ln_abs_det(&m, NX);
            assert!(
                // Gill's step applied to the linear equation has determinant exp(h tr J)
                // only to fifth order in h: parts in ten million over a period.
                (ln - tr * span).abs() < 1e-6 * (tr * span).abs(),
                "ln det M = {ln} vs trace J tau = {} ({} crossings)",
                tr * span,
                s.stats().located_crossings - crossings
            );
        }
    }

    #[test]
    fn the_lyapunov_spectrum_sums_to_the_divergence_of_the_field() {
        for (omega, en) in [(1.0, 0.3), (0.76, 1.2)] {
            let mut s = GearSlave::new();
            s.set_real(GearVar::Omega as u32, omega);
            s.set_real(GearVar::En as u32, en);
            s.set_integer(GearVar::Lyapunov as u32, 3);
            s.initialize().expect("initialises");
            let period = s.get_real(GearVar::MeshPeriod as u32);
            s.do_step(37.5 * period).expect("run");
            s.do_step(12.25 * period).expect("run");
            let time = s.get_real(GearVar::LyapunovTime as u32);
            let total: f64 = (0..NX as u32)
                .map(|i| s.get_real(crate::variational::SPECTRUM_BASE + i))
                .sum();
            let tr = trace_of_jacobian(s.model(), [1.0, 1.0], 0.0);
            assert!(
                // The QR sums are ln |det Φ| exactly; Φ is Gill's, as above.
                (total / time - tr).abs() < 1e-6 * tr.abs(),
                "omega {omega}: sum of the exponents {} vs trace J {tr}",
                total / time
            );
        }
    }
}
