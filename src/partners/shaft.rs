//! The Shaft slave: a torsional spring-damper between two inertias, the one at its drive
//! end a (`J_a`: the motor's rotor and the shaft's drive half) inside the model, the one at
//! its end b (a pinion) outside, at the port pair (torque `T_b` out, speed `w_b` in):
//!
//! ```text
//! J_a w_a′ = T_a − T_b,     φ′ = w_a − w_b,     θ_a′ = w_a,
//! T_b = k φ + d (w_a − w_b)                    [N·m], the torque on end b
//! ```
//!
//! with the twist φ = θ_a − θ_b [rad]. Inputs: the drive torque `T_a` [N·m] on end a and
//! the speed `w_b` [rad/s] of end b, both held over a communication step. Outputs: the speed
//! `w_a` and angle `theta_a` of end a (what a motor measures, and the exact work
//! T_a Δθ_a of a held drive torque), the twist `phi`, `T_b`, the stored energy
//! E = ½ J_a w_a² + ½ k φ² (`energy`, of which `spring_energy` ½ k φ²), the energy
//! dissipated by the damper E_d = ∫ d (w_a − w_b)² dt, and the port works
//! W_a = ∫ T_a w_a dt, W_b = ∫ T_b w_b dt, all integrated with the state, so that
//! W_a − W_b = ΔE + E_d holds to the integration error.
//!
//! With end b held (w_b = 0) it is the clamped shaft: natural frequency √(k/J_a), damping
//! ratio d/(2√(k J_a)) (the calculated parameters). Substeps of the classical Runge–Kutta
//! method of at most 0.1/(√(k/J_a) + d/J_a) seconds, at least 60 per period.
//!
//! Model Exchange: the state vector is (w_a, φ, θ_a, E_d, W_a, W_b), the six integrated in
//! Co-Simulation, with the rates above; the field is smooth (polynomial) in the states and
//! inputs, so there are no event indicators.
#![forbid(unsafe_code)]

use super::{rk4, substeps};
use crate::model_table;
use crate::slave::{Slave, SlaveError};
use crate::variables::{
    calc_param, derivative, real_input, real_output, real_param, Bound, ModelInfo, NoRecorder,
    Range, Variability::Fixed, Variable, NO_RECORDER_NAMES,
};

const W_A: usize = 0;
const PHI: usize = 1;
const THETA_A: usize = 2;
const DISSIPATED: usize = 3;
const WORK_A: usize = 4;
const WORK_B: usize = 5;

/// (0, 1e9]: positive and small enough that the derived rates stay far from overflow.
const STIFF: Range = Range {
    min: Bound::Exclusive(0.0),
    max: Bound::Inclusive(1e9),
};

model_table! {
    /// Value references of Shaft.
    enum ShaftVar for ShaftSlave, snapshot ();
    @ 1 {
        JA = real_param("J_a", 0.01, Some("kg.m2"), Fixed, Range { min: Bound::Exclusive(1e-9), max: Bound::Inclusive(1e6) }, "Inertia at the drive end a (the motor's rotor and the shaft's drive half)"),
            field |s| s.j_a;
        K = real_param("k", 2e4, Some("N.m/rad"), Fixed, STIFF, "Torsional stiffness"),
            field |s| s.k;
        D = real_param("d", 1.5, Some("N.m.s/rad"), Fixed, Range::closed(0.0, 1e9), "Torsional damping coefficient"),
            field |s| s.d;
    }
    @ 10 {
        TA = real_input("T_a", 400.0, Some("N.m"), "Drive torque on end a (positive: driving)"),
            field |s| s.t_a;
        WB = real_input("w_b", 1088.68, Some("rad/s"), "Speed of end b (the driven inertia)"),
            field |s| s.w_b;
    }
    @ 20 {
        WA = real_output("w_a", Some(1088.68), Some("rad/s"), "Speed of end a; its start value is the speed at the start"),
            get |s| s.y[W_A], field |s| s.start[0];
        Phi = real_output("phi", Some(0.02), Some("rad"), "Twist theta_a - theta_b; its start value is the twist at the start"),
            get |s| s.y[PHI], field |s| s.start[1];
        ThetaA = real_output("theta_a", None, Some("rad"), "Angle of end a since the start"),
            get |s| s.y[THETA_A];
        TB = real_output("T_b", None, Some("N.m"), "Torque of the shaft on end b, k phi + d (w_a - w_b)"),
            get |s| s.torque(&s.y);
        Energy = real_output("energy", None, Some("J"), "Stored energy 1/2 J_a w_a^2 + 1/2 k phi^2"),
            get |s| 0.5 * s.j_a * s.y[W_A] * s.y[W_A] + s.spring_energy();
        SpringEnergy = real_output("spring_energy", None, Some("J"), "Energy of the spring 1/2 k phi^2"),
            get |s| s.spring_energy();
        DissipatedEnergy = real_output("dissipated_energy", None, Some("J"), "Energy dissipated by the damper since the start, integral of d (w_a - w_b)^2 dt"),
            get |s| s.y[DISSIPATED];
        WorkA = real_output("work_a", None, Some("J"), "Work of the drive torque on end a since the start, integral of T_a w_a dt"),
            get |s| s.y[WORK_A];
        WorkB = real_output("work_b", None, Some("J"), "Work of the shaft on end b since the start, integral of T_b w_b dt"),
            get |s| s.y[WORK_B];
    }
    @ 40 {
        NaturalFrequency = calc_param("natural_frequency", Some("rad/s"), Fixed, "Natural frequency of the clamped shaft (w_b = 0), sqrt(k/J_a)"),
            get |s| (s.k / s.j_a).sqrt();
        DampingRatio = calc_param("damping_ratio", None, Fixed, "Damping ratio of the clamped shaft, d/(2 sqrt(k J_a))"),
            get |s| s.d / (2.0 * (s.k * s.j_a).sqrt());
    }
    // Model Exchange: the derivatives of the states, in the order of the state vector.
    @ 50 {
        DerWA = derivative("der(w_a)", ShaftVar::WA as u32, Some("rad/s2"), "Time derivative of w_a, (T_a - T_b)/J_a"),
            get |s| s.rates(&s.y)[W_A];
        DerPhi = derivative("der(phi)", ShaftVar::Phi as u32, Some("rad/s"), "Time derivative of phi, w_a - w_b"),
            get |s| s.rates(&s.y)[PHI];
        DerThetaA = derivative("der(theta_a)", ShaftVar::ThetaA as u32, Some("rad/s"), "Time derivative of theta_a, w_a"),
            get |s| s.rates(&s.y)[THETA_A];
        DerDissipatedEnergy = derivative("der(dissipated_energy)", ShaftVar::DissipatedEnergy as u32, Some("W"), "Time derivative of dissipated_energy, d (w_a - w_b)^2"),
            get |s| s.rates(&s.y)[DISSIPATED];
        DerWorkA = derivative("der(work_a)", ShaftVar::WorkA as u32, Some("W"), "Time derivative of work_a, T_a w_a"),
            get |s| s.rates(&s.y)[WORK_A];
        DerWorkB = derivative("der(work_b)", ShaftVar::WorkB as u32, Some("W"), "Time derivative of work_b, T_b w_b"),
            get |s| s.rates(&s.y)[WORK_B];
    }
    // Whether the instance is one of Model Exchange (saved, so a restored state keeps it).
    state |s| s.model_exchange;
    state |s| s.y[W_A];
    state |s| s.y[PHI];
    state |s| s.y[THETA_A];
    state |s| s.y[DISSIPATED];
    state |s| s.y[WORK_A];
    state |s| s.y[WORK_B];
    state |s| s.initialized;
    recorder |_s| NoRecorder, @ 1001, names NO_RECORDER_NAMES, descriptions [""];
}

/// Every Shaft variable, in ascending value references.
pub static SHAFT_VARIABLES: &[Variable] = &ALL_VARIABLES;

/// The Shaft model description.
pub static SHAFT_INFO: ModelInfo = ModelInfo {
    identifier: "Shaft",
    description: "Torsional spring-damper shaft with the drive-end inertia J_a: drive torque T_a and driven-end speed w_b in, driven-end torque T_b = k phi + d (w_a - w_b) and drive-end speed w_a out, with its stored and dissipated energy; drivetrain partner of CombiningGear",
    variables: SHAFT_VARIABLES,
    default_experiment: (0.0, 0.1, 1e-4),
    event_indicators: &[],
    model_exchange: true,
};

/// The Shaft slave.
#[derive(Debug, Clone)]
pub struct ShaftSlave {
    j_a: f64,
    k: f64,
    d: f64,
    t_a: f64,
    w_b: f64,
    /// Start values of w_a and φ.
    start: [f64; 2],
    /// State: w_a, φ, θ_a, E_d, W_a, W_b.
    y: [f64; 6],
    initialized: bool,
    model_exchange: bool,
}

impl Default for ShaftSlave {
    fn default() -> Self {
        Self::new()
    }
}

impl ShaftSlave {
    /// A slave with the start values of the table.
    pub fn new() -> Self {
        let mut s = Self {
            j_a: 1.0,
            k: 1.0,
            d: 0.0,
            t_a: 0.0,
            w_b: 0.0,
            start: [0.0; 2],
            y: [0.0; 6],
            initialized: false,
            model_exchange: false,
        };
        ShaftVar::apply_starts(&mut s);
        s.start_state();
        s
    }

    fn start_state(&mut self) {
        self.y = [self.start[0], self.start[1], 0.0, 0.0, 0.0, 0.0];
    }

    /// T_b [N·m] in state `y` at the held w_b.
    fn torque(&self, y: &[f64; 6]) -> f64 {
        self.k * y[PHI] + self.d * (y[W_A] - self.w_b)
    }

    fn spring_energy(&self) -> f64 {
        0.5 * self.k * self.y[PHI] * self.y[PHI]
    }

    fn rates(&self, y: &[f64; 6]) -> [f64; 6] {
        let slip = y[W_A] - self.w_b;
        let tb = self.k * y[PHI] + self.d * slip;
        [
            (self.t_a - tb) / self.j_a,
            slip,
            y[W_A],
            self.d * slip * slip,
            self.t_a * y[W_A],
            tb * self.w_b,
        ]
    }

    fn step_count(&self, h: f64) -> Result<u64, String> {
        let rate = (self.k / self.j_a).sqrt() + self.d / self.j_a;
        substeps(h, 0.1 / rate, "0.1/(sqrt(k/J_a) + d/J_a)")
    }
}

impl Slave for ShaftSlave {
    fn info(&self) -> &'static ModelInfo {
        &SHAFT_INFO
    }

    fn after_set(&mut self, _vr: u32) {
        if !self.initialized {
            self.start_state();
        }
    }

    fn initialize(&mut self) -> Result<(), SlaveError> {
        self.start_state();
        self.initialized = true;
        Ok(())
    }

    fn check_step(&self, h: f64) -> Result<(), String> {
        self.step_count(h).map(|_| ())
    }

    fn do_step(&mut self, h: f64) -> Result<(), SlaveError> {
        let n = self
            .step_count(h)
            .map_err(|detail| SlaveError::Diverged { detail })?;
        let hs = h / n as f64;
        let mut y = self.y;
        for _ in 0..n {
            y = rk4(|_, y| self.rates(y), 0.0, &y, hs);
        }
        if let Some(i) = y.iter().position(|x| !x.is_finite()) {
            return Err(SlaveError::Diverged {
                detail: format!("state component {i} = {} is not finite", y[i]),
            });
        }
        self.y = y;
        Ok(())
    }

    fn check_decoded(&self) -> Result<(), SlaveError> {
        if self.y.iter().any(|x| !x.is_finite()) {
            return Err(SlaveError::Decode("non-finite shaft state".into()));
        }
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

/// Shaft in Model Exchange: state `[w_a, φ, θ_a, E_d, W_a, W_b]`, no event indicators.
impl crate::me::ModelExchange for ShaftSlave {
    fn enter_model_exchange(&mut self) {
        self.model_exchange = true;
    }

    fn is_model_exchange(&self) -> bool {
        self.model_exchange
    }

    fn continuous_states(&self, x: &mut [f64]) {
        x.copy_from_slice(&self.y);
    }

    fn check_continuous_states(&self, x: &[f64]) -> Result<(), String> {
        if let Some(i) = x.iter().position(|v| !v.is_finite()) {
            let name = SHAFT_INFO.states().nth(i).map_or("?", |(s, _)| s.name);
            return Err(format!("x[{i}] ({name}) = {} is not finite", x[i]));
        }
        let mut s = self.clone();
        s.y.copy_from_slice(x);
        s.check_outputs()
            .map_err(|e| format!("with this state {e} would not be a finite number"))
    }

    fn set_continuous_states(&mut self, x: &[f64]) {
        self.y.copy_from_slice(x);
    }

    fn derivatives(&self, dx: &mut [f64]) {
        dx.copy_from_slice(&self.rates(&self.y));
    }

    fn event_indicators(&self, _z: &mut [f64]) {}

    /// The start speed for w_a and θ_a (at least 1 rad/s, rad), 0.1 rad for φ, and the
    /// kinetic energy at that speed for the energies (at least 1 J).
    fn nominals(&self, x: &mut [f64]) {
        let w = self.start[0].abs().max(1.0);
        let e = (0.5 * self.j_a * w * w).max(1.0);
        x.copy_from_slice(&[w, 0.1, w, e, e, e]);
    }

    /// The exact Jacobian of the polynomial field in the states and the inputs T_a, w_b.
    fn directional_derivative(&self, dx: &[f64], du: &[(u32, f64)], out: &mut [f64]) {
        let input = |v: ShaftVar| -> f64 {
            du.iter()
                .filter(|(vr, _)| *vr == v as u32)
                .map(|(_, d)| d)
                .sum()
        };
        let (dta, dwb) = (input(ShaftVar::TA), input(ShaftVar::WB));
        let y = &self.y;
        let slip = y[W_A] - self.w_b;
        let tb = self.torque(y);
        let dslip = dx[W_A] - dwb;
        let dtb = self.k * dx[PHI] + self.d * dslip;
        out.copy_from_slice(&[
            (dta - dtb) / self.j_a,
            dslip,
            dx[W_A],
            2.0 * self.d * slip * dslip,
            dta * y[W_A] + self.t_a * dx[W_A],
            dtb * self.w_b + tb * dwb,
        ]);
    }

    fn jacobian_inputs(&self) -> &'static [u32] {
        &[ShaftVar::TA as u32, ShaftVar::WB as u32]
    }

    fn check_model_exchange(&self) -> Result<(), String> {
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn shaft(settings: &[(ShaftVar, f64)]) -> ShaftSlave {
        crate::variables::initialized_with(settings)
    }

    #[test]
    fn every_row_reads_its_type_and_has_a_field_exactly_when_settable() {
        crate::variables::check_table::<ShaftVar>();
    }

    /// The clamped shaft released from a twist: (natural frequency, damping ratio) measured
    /// from the zero crossings and the successive maxima of φ, and the analytic ones.
    fn free_vibration(j_a: f64, k: f64, d: f64) -> ((f64, f64), (f64, f64)) {
        let mut s = shaft(&[
            (ShaftVar::JA, j_a),
            (ShaftVar::K, k),
            (ShaftVar::D, d),
            (ShaftVar::TA, 0.0),
            (ShaftVar::WB, 0.0),
            (ShaftVar::WA, 0.0),
            (ShaftVar::Phi, 0.01),
        ]);
        let wn = s.get_real(ShaftVar::NaturalFrequency as u32);
        let zeta = s.get_real(ShaftVar::DampingRatio as u32);
        let h = 2.0 * std::f64::consts::PI / wn / 400.0;
        let (mut crossings, mut peaks) = (Vec::new(), Vec::new());
        let (mut p0, mut p1) = (f64::NAN, s.get_real(ShaftVar::Phi as u32));
        for i in 1..=4000 {
            s.do_step(h).expect("step");
            let p2 = s.get_real(ShaftVar::Phi as u32);
            let t = i as f64 * h;
            if p1 < 0.0 && p2 >= 0.0 {
                crossings.push(t - h * p2 / (p2 - p1));
            }
            if p1 > p0 && p1 >= p2 {
                // The parabola through the three samples: its vertex.
                let c = 0.5 * (p0 - 2.0 * p1 + p2);
                peaks.push(p1 - (p2 - p0).powi(2) / (16.0 * c));
            }
            (p0, p1) = (p1, p2);
        }
        let n = crossings.len() - 1;
        let wd = 2.0 * std::f64::consts::PI * n as f64 / (crossings[n] - crossings[0]);
        let m = peaks.len() - 1;
        let delta = (peaks[0] / peaks[m]).ln() / m as f64; // logarithmic decrement
        let zeta_measured = delta / (4.0 * std::f64::consts::PI.powi(2) + delta * delta).sqrt();
        let wn_measured = wd / (1.0 - zeta_measured * zeta_measured).sqrt();
        ((wn_measured, zeta_measured), (wn, zeta))
    }

    #[test]
    fn the_clamped_shaft_rings_at_its_natural_frequency_and_damping() {
        let ((wn, zeta), (wn0, zeta0)) = free_vibration(0.01, 2e4, 1.5);
        println!("clamped shaft: ωn {wn} rad/s (analytic {wn0}), ζ {zeta} (analytic {zeta0})");
        assert!((wn0 - 1_414.213_562_373_095).abs() < 1e-9);
        // Measured: both to 1.3e-8 relative (RK4 at 63 substeps per period).
        assert!((wn / wn0 - 1.0).abs() < 1e-6, "ωn {wn} vs {wn0}");
        assert!((zeta / zeta0 - 1.0).abs() < 1e-5, "ζ {zeta} vs {zeta0}");
    }

    #[test]
    fn the_port_works_balance_the_stored_and_dissipated_energy() {
        // Driven at end a, end b turning: W_a − W_b = ΔE + E_d.
        let mut s = shaft(&[(ShaftVar::TA, 500.0), (ShaftVar::WB, 1000.0)]);
        let e0 = s.get_real(ShaftVar::Energy as u32);
        for i in 0..1000 {
            s.set_real(ShaftVar::WB as u32, 1000.0 + 50.0 * (i as f64 * 0.01).sin());
            s.do_step(1e-5).expect("step");
        }
        let g = |v: ShaftVar| s.get_real(v as u32);
        let residual = g(ShaftVar::WorkA)
            - g(ShaftVar::WorkB)
            - (g(ShaftVar::Energy) - e0)
            - g(ShaftVar::DissipatedEnergy);
        println!(
            "shaft balance: residual {residual:.3e} J of W_a = {} J",
            g(ShaftVar::WorkA)
        );
        assert!(g(ShaftVar::DissipatedEnergy) > 0.0);
        assert!(
            residual.abs() < 1e-9 * g(ShaftVar::WorkA).abs(),
            "residual {residual} J"
        );
        // W_a is the held torque times the angle of end a.
        assert!(
            (g(ShaftVar::WorkA) - 500.0 * g(ShaftVar::ThetaA)).abs() < 1e-9 * g(ShaftVar::WorkA)
        );
    }
}
