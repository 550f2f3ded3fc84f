//! The SpurGearPair slave: the Kahraman–Singh gear pair of [`crate::model::SpurGearPair`]
//! behind the same solver, engine and FMI layer as CombiningGear, so the harness can be
//! validated against a model with known answers. Time unit: the inverse natural frequency.
#![forbid(unsafe_code)]

use crate::engine::{
    advance_block, Dynamics, Engine, NoIntegrals, Numerics, RECORDER_CAPACITY, SAMPLE_WIDTH,
};
use crate::model::{
    SpurGearPair, SpurPair, SpurTangent, SpurVariational, SPUR_N, SPUR_NA, SPUR_NV, SPUR_P,
};
use crate::model_table;
use crate::slave::{Reader, Slave, SlaveError, Writer};
use crate::solver::{Integrator, OdeSystem, SolverError, SolverSettings};
use crate::variables::{
    bool_param, calc_param, derivative, int_output, int_param, real_output, real_param, tunable,
    Bound, ModelInfo, Range, Variability::Tunable, Variable,
};
use crate::variational::{Sensitivity, SENSITIVITY_STEP};
use seq_macro::seq;
use std::f64::consts::TAU;

const FORCE: Range = Range::closed(-1e3, 1e3);

model_table! {
    /// Value references of SpurGearPair.
    enum SpurVar for SpurSlave, snapshot ();
    @ 1 {
        Zeta = real_param("zeta", 0.05, None, Tunable, Range::NON_NEGATIVE, "Damping ratio"),
            field |s| s.model.zeta;
        Fm = real_param("Fm", 0.1, None, Tunable, FORCE, "Mean (static) force, in units of the backlash stiffness force"),
            field |s| s.model.fm;
        Fa = real_param("Fa", 0.02, None, Tunable, FORCE, "Amplitude of the transmission-error excitation Fa Omega^2 cos(Omega tau)"),
            field |s| s.model.fa;
        Alpha = real_param("alpha", 0.0, None, Tunable, Range::UNIT, "Mesh stiffness variation, in [0, 1)"),
            field |s| s.model.alpha;
        Omega = real_param("omega", 0.8, None, Tunable, Range { min: Bound::Exclusive(0.0), max: Bound::Inclusive(1e3) }, "Dimensionless mesh frequency Omega"),
            field |s| s.model.omega;
    }
    numerics @ 6 {
        lyapunov_d0: "Separation L0 of the two-trajectory method",
        record_poincare: "Record one Poincare sample per mesh period into the poincare_* outputs",
    };
    @ 36 {
        Monodromy = tunable(bool_param("monodromy", false, "Integrate the variational equations of (x, x') over each doStep: the monodromy matrix of the step into monodromy[i,j] and, with monodromy_parameter, the parameter derivative into parameter_derivative[i]; not with lyapunov > 0; tunable")),
            field |s| s.numerics.monodromy;
        MonodromyParameter = tunable(int_param("monodromy_parameter", 0, 0, 99, "0, or the value reference of the parameter p (zeta, Fm, Fa, alpha, omega) of parameter_derivative[i] = d state[i](end)/d p; tunable")),
            field |s| s.numerics.monodromy_parameter;
    }
    // The integrals switch of the shared numerics: this model has none, so it stays off.
    state |s| s.numerics.integrals;
    @ 20 {
        X = real_output("x", Some(0.0), None, "Dynamic transmission error, in units of the half backlash"),
            get |s| s.engine.z[0], field |s| s.start[0];
        XRate = real_output("x_rate", Some(0.0), None, "dx/dtau"),
            get |s| s.engine.z[1], field |s| s.start[1];
        Contact = int_output("contact", "Contact state: +1 drive side, 0 in the backlash gap, -1 back side"),
            get |s| i32::from(s.engine.z[0] > 1.0) - i32::from(s.engine.z[0] < -1.0);
        Phase = real_output("phase", None, Some("rad"), "Mesh phase Omega tau, in [0, 2 pi)"),
            get |s| crate::model::wrap_tau(s.engine.z[2]);
        LyapunovSum = real_output("lyapunov_sum", None, None, "Running sum of ln(L_i/L0) of the largest-Lyapunov-exponent estimate"),
            get |s| s.engine.lyapunov_sum_now(s.numerics.method());
        LyapunovTime = real_output("lyapunov_time", None, None, "Dimensionless time covered by lyapunov_sum"),
            get |s| s.engine.lyapunov_time;
        PoincareCount = int_output("poincare_count", "Poincare samples taken in the last doStep (the last 128 of them are in the poincare_* outputs)"),
            get |s| i32::try_from(s.engine.samples_taken).unwrap_or(i32::MAX);
    }
    // Model Exchange: the mesh phase as a continuous state, and the derivative of each state
    // (the state vector is x, x_rate, phi).
    @ 40 {
        Phi = real_output("phi", None, Some("rad"), "Continuous state: the mesh phase Omega tau; in Co-Simulation kept in [0, 2 pi) (= phase), in Model Exchange integrated by the importer without wrapping (phase is phi mod 2 pi)"),
            get |s| s.engine.z[2];
        DerX = derivative("der(x)", SpurVar::X as u32, None, "Time derivative of x (= x_rate)"),
            get |s| s.derivative(0);
        DerXRate = derivative("der(x_rate)", SpurVar::XRate as u32, None, "Time derivative of x_rate"),
            get |s| s.derivative(1);
        DerPhi = derivative("der(phi)", SpurVar::Phi as u32, Some("rad"), "Time derivative of phi (= omega; the time unit is the inverse natural frequency)"),
            get |s| s.derivative(2);
    }
    // Whether the instance is one of Model Exchange (saved, so a restored state keeps it).
    state |s| s.model_exchange;
    @ 30 {
        MeshPeriod = calc_param("mesh_period", Some("s"), Tunable, "One mesh period 2 pi/Omega (time unit: inverse natural frequency)"),
            get |s| TAU / s.model.omega;
    }
    // The oscillatory states by number, as CombiningGear's `state[i]`: the same start
    // values as x and x_rate (one field each; setting either name sets both).
    @ 10001 {
        State1 = real_output("state[1]", Some(0.0), None, "Oscillatory state 1: x (the same value as x; setting either sets both); its start value may be set before initialization"),
            get |s| s.engine.z[0], field |s| s.start[0];
        State2 = real_output("state[2]", Some(0.0), None, "Oscillatory state 2: dx/dtau (the same value as x_rate; setting either sets both); its start value may be set before initialization"),
            get |s| s.engine.z[1], field |s| s.start[1];
    }
    recorder |s| s.engine, @ 1001, names RECORDER_NAMES, descriptions [
        "x at Poincare sample k of the last doStep (k <= poincare_count)",
        "x_rate at Poincare sample k of the last doStep",
    ];
}

seq!(K in 1..=128 {
    /// Names of the recorder outputs: x and x′ of each Poincaré sample.
    const RECORDER_NAMES: [[&str; RECORDER_CAPACITY]; 2] = [
        [#(concat!("poincare_x[", K, "]"),)*],
        [#(concat!("poincare_x_rate[", K, "]"),)*],
    ];
});

/// Every SpurGearPair variable, in ascending value references.
pub static SPUR_VARIABLES: &[Variable] = &SPUR_TABLE;

const VARIATIONAL_LEN: usize = crate::variational::table_len(SPUR_P);

/// The table's variables and the variational outputs, sorted (the numbered states and
/// the variational outputs lie above the recorder's).
static SPUR_TABLE: [Variable; SpurVar::COUNT + RECORDER_LEN + VARIATIONAL_LEN] =
    crate::variables::sorted_by_vr(crate::variables::concat_tables(
        &TABLE,
        &crate::variational::output_table::<SPUR_P, VARIATIONAL_LEN>(
            &[
                ["monodromy[1,1]", "monodromy[1,2]"],
                ["monodromy[2,1]", "monodromy[2,2]"],
            ],
            &["parameter_derivative[1]", "parameter_derivative[2]"],
            &["lyapunov_spectrum_sum[1]", "lyapunov_spectrum_sum[2]"],
        ),
    ));

/// The SpurGearPair model description.
pub static SPUR_INFO: ModelInfo = ModelInfo {
    identifier: "SpurGearPair",
    description: "Single-degree-of-freedom spur gear pair with backlash (Kahraman and Singh): x'' + 2 zeta x' + (1 + alpha cos Omega tau) f(x) = Fm + Fa Omega^2 cos Omega tau, dead zone of half width 1; validation model sharing CombiningGear's solver and FMI layer",
    variables: SPUR_VARIABLES,
    // 300 mesh periods at Ω = 0.8, communicated once per mesh period.
    default_experiment: (0.0, 300.0 * TAU / 0.8, TAU / 0.8),
    event_indicators: SPUR_EVENT_INDICATORS,
    model_exchange: true,
};

/// The event indicators of Model Exchange, in the order of `fmi2GetEventIndicators`.
const SPUR_EVENT_INDICATORS: &[&str] = &[
    "x - 1: the teeth enter or leave drive-side contact",
    "x + 1: the teeth enter or leave back-side contact",
];

const DIVERGENCE_LIMIT: f64 = 1e8;

impl Dynamics<SPUR_N, SPUR_NA> for SpurGearPair {
    type Pair<'a> = SpurPair<'a>;
    type Tangent<'a> = SpurTangent<'a>;
    type Integrals<'a> = NoIntegrals<'a, SpurGearPair, SPUR_N, SPUR_NA>;

    fn pair(&self) -> SpurPair<'_> {
        SpurPair(self)
    }

    fn tangent(&self) -> SpurTangent<'_> {
        SpurTangent(self)
    }

    fn integrals(&self) -> Self::Integrals<'_> {
        NoIntegrals(self)
    }

    fn normalize(&self, y: &mut [f64]) {
        if !(0.0..TAU).contains(&y[2]) {
            y[2] = crate::model::wrap_tau(y[2]);
        }
    }

    fn sample_rate(&self) -> f64 {
        self.omega
    }

    fn sample(&self, y: &[f64]) -> [f64; SAMPLE_WIDTH] {
        [y[0], y[1], 0.0, 0.0]
    }

    fn advance_variational(
        &self,
        integrator: &mut Integrator,
        y: &mut [f64; SPUR_N],
        block: &mut [f64],
        sensitivity: Option<&Sensitivity<Self>>,
        span: f64,
        settings: &SolverSettings,
        observe: &mut dyn FnMut(&mut [f64], f64),
    ) -> Result<(), SolverError> {
        let sys = SpurVariational {
            model: self,
            sensitivity,
        };
        advance_block::<SPUR_N, SPUR_NV, _>(
            &sys,
            integrator,
            y,
            block,
            span,
            settings,
            |y| self.normalize(y),
            observe,
        )
    }
}

/// The SpurGearPair slave.
#[derive(Debug, Clone)]
pub struct SpurSlave {
    model: SpurGearPair,
    numerics: Numerics,
    start: [f64; 2],
    engine: Engine<SPUR_N, SPUR_NA>,
    initialized: bool,
    /// A Model Exchange instance: the importer integrates the state ([`crate::me`]).
    model_exchange: bool,
}

impl Default for SpurSlave {
    fn default() -> Self {
        Self::new()
    }
}

impl SpurSlave {
    /// A slave with the start values of the table.
    pub fn new() -> Self {
        let mut s = Self {
            model: SpurGearPair {
                zeta: 0.0,
                fm: 0.0,
                fa: 0.0,
                alpha: 0.0,
                omega: 0.0,
            },
            numerics: Numerics::default(),
            start: [0.0; 2],
            engine: Engine::new(&[0.0; SPUR_N], None, 0.0),
            initialized: false,
            model_exchange: false,
        };
        SpurVar::apply_starts(&mut s);
        s.start_state();
        s
    }

    /// The model as parameterised.
    pub fn model(&self) -> &SpurGearPair {
        &self.model
    }

    /// The integrator's counters.
    pub fn stats(&self) -> crate::solver::Stats {
        self.engine.integrator.stats
    }

    fn start_state(&mut self) {
        let y0 = [self.start[0], self.start[1], 0.0];
        self.engine = Engine::new(&y0, self.numerics.method(), self.numerics.d0);
    }

    /// The models at the parameter `monodromy_parameter` names moved by ±ε (see
    /// [`crate::variational::Sensitivity`]), when the parameter derivative is asked for.
    fn sensitivity(&self) -> Option<Sensitivity<SpurGearPair>> {
        let vr = u32::try_from(self.numerics.monodromy_parameter).ok()?;
        if !self.numerics.monodromy || vr == 0 {
            return None;
        }
        let p = self.get_real(vr);
        let eps = SENSITIVITY_STEP * p.abs().max(1.0);
        let at = |x: f64| {
            let mut t = self.clone();
            SpurVar::write_real(&mut t, vr, x);
            t.model
        };
        Some(Sensitivity {
            plus: at(p + eps),
            minus: at(p - eps),
            width: (p + eps) - (p - eps),
        })
    }

    fn check_variational(numerics: &Numerics) -> Result<(), String> {
        numerics.check_companion("integrals")?;
        crate::variational::check_settings(&SPUR_INFO, numerics, false)
    }
}

impl Slave for SpurSlave {
    fn info(&self) -> &'static ModelInfo {
        &SPUR_INFO
    }

    fn get_real(&self, vr: u32) -> f64 {
        crate::variational::output(self.engine.variational.as_deref(), SPUR_P, vr)
            .unwrap_or_else(|| SpurVar::read_real(self, vr))
    }

    /// Before initialisation the start state follows the values set.
    fn after_set(&mut self, _vr: u32) {
        if !self.initialized {
            self.start_state();
        }
    }

    fn check_set(&self, vr: u32, value: f64) -> Result<(), String> {
        if vr == SpurVar::MonodromyParameter as u32 {
            crate::variational::check_parameter(&SPUR_INFO, value as i32)?;
        }
        if self.model_exchange {
            if let Some(v) = SPUR_INFO.variable(vr) {
                crate::me::check_numerics_set(&self.numerics, None, v.name, value)?;
            }
        }
        if self.initialized {
            let mut n = self.numerics;
            if vr == SpurVar::Lyapunov as u32 {
                n.lyapunov = value as i32;
            } else if vr == SpurVar::Monodromy as u32 {
                n.monodromy = value != 0.0;
            }
            Self::check_variational(&n)?;
        }
        Ok(())
    }

    fn initialize(&mut self) -> Result<(), SlaveError> {
        Self::check_variational(&self.numerics).map_err(SlaveError::Inconsistent)?;
        self.start_state();
        self.initialized = true;
        Ok(())
    }

    fn check_step(&self, h: f64) -> Result<(), String> {
        self.numerics.check_step(h, h, self.model.omega)
    }

    fn do_step(&mut self, h: f64) -> Result<(), SlaveError> {
        let rate = self.model.omega;
        let sensitivity = self.sensitivity();
        // The outputs are the states themselves, which the engine keeps finite.
        self.engine.step(
            &self.model,
            h,
            &self.numerics,
            rate,
            DIVERGENCE_LIMIT,
            sensitivity.as_ref(),
            |_| Ok(()),
        )
    }

    fn encode(&self, out: &mut Vec<u8>) {
        let mut w = Writer::new(out);
        SpurVar::encode_fields(self, &mut w);
        self.engine.encode(&mut w);
        w.bool(self.initialized);
        self.engine.encode_variational(&mut w);
    }

    fn decode(&mut self, bytes: &[u8]) -> Result<(), SlaveError> {
        let mut r = Reader::new(bytes);
        let mut s = self.clone();
        SpurVar::decode_fields(&mut s, &mut r)?;
        s.engine = Engine::decode(&mut r)?;
        s.initialized = r.bool()?;
        s.engine.decode_variational(&mut r)?;
        r.finish()?;
        SpurVar::check_fields(&s)?;
        if s.model_exchange {
            // The importer integrates the mesh phase without wrapping it.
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

impl SpurSlave {
    /// The time derivative of state `k` at the current state (time in units of the inverse
    /// natural frequency).
    fn derivative(&self, k: usize) -> f64 {
        let mut f = [0.0; SPUR_N];
        self.model.rhs(&self.engine.state(), &mut f);
        f[k]
    }
}

/// SpurGearPair in Model Exchange: state `[x, x_rate, phi]`, event indicators x ∓ 1.
impl crate::me::ModelExchange for SpurSlave {
    fn enter_model_exchange(&mut self) {
        self.model_exchange = true;
    }

    fn is_model_exchange(&self) -> bool {
        self.model_exchange
    }

    fn continuous_states(&self, x: &mut [f64]) {
        x.copy_from_slice(&self.engine.z[..SPUR_N]);
    }

    fn check_continuous_states(&self, x: &[f64]) -> Result<(), String> {
        if let Some(i) = x.iter().position(|v| !v.is_finite()) {
            let name = SPUR_INFO.states().nth(i).map_or("?", |(s, _)| s.name);
            return Err(format!("x[{i}] ({name}) = {} is not finite", x[i]));
        }
        let mut y = [0.0; SPUR_N];
        y.copy_from_slice(x);
        let mut f = [0.0; SPUR_N];
        self.model.rhs(&y, &mut f);
        if f.iter().all(|v| v.is_finite()) {
            Ok(())
        } else {
            Err("with this state a derivative would not be a finite number".into())
        }
    }

    fn set_continuous_states(&mut self, x: &[f64]) {
        self.engine.z[..SPUR_N].copy_from_slice(x);
    }

    fn derivatives(&self, dx: &mut [f64]) {
        let mut f = [0.0; SPUR_N];
        self.model.rhs(&self.engine.state(), &mut f);
        dx.copy_from_slice(&f);
    }

    fn event_indicators(&self, z: &mut [f64]) {
        let x = self.engine.z[0];
        z.copy_from_slice(&[x - 1.0, x + 1.0]);
    }

    fn nominals(&self, x: &mut [f64]) {
        x.fill(1.0);
    }

    /// The Jacobian of (x′, x″, φ′) ([`SpurGearPair::jacobian_times`]); at x = ±1 the
    /// gap's slope. The model has no inputs.
    fn directional_derivative(&self, dx: &[f64], _du: &[(u32, f64)], out: &mut [f64]) {
        let mut v = [0.0; SPUR_N];
        v.copy_from_slice(dx);
        let mut jv = [0.0; SPUR_N];
        self.model.jacobian_times(&self.engine.state(), &v, &mut jv);
        out.copy_from_slice(&jv);
    }

    fn jacobian_inputs(&self) -> &'static [u32] {
        &[]
    }

    fn check_model_exchange(&self) -> Result<(), String> {
        crate::me::check_numerics(&self.numerics, None)
    }
}

/// The validation case's defaults: the start values of the table.
impl Default for SpurGearPair {
    fn default() -> Self {
        SpurSlave::new().model
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn run(omega: f64, fm: f64, fa: f64, lyapunov: i32) -> SpurSlave {
        let mut s = SpurSlave::new();
        s.set_real(SpurVar::Omega as u32, omega);
        s.set_real(SpurVar::Fm as u32, fm);
        s.set_real(SpurVar::Fa as u32, fa);
        s.set_real(SpurVar::X as u32, 1.0 + fm);
        s.set_integer(SpurVar::Lyapunov as u32, lyapunov);
        s.set_boolean(SpurVar::RecordPoincare as u32, true);
        s.initialize().expect("initialise");
        s
    }

    #[test]
    fn every_row_reads_its_type_and_has_a_field_exactly_when_settable() {
        crate::variables::check_table::<SpurVar>();
    }

    #[test]
    fn no_impact_response_has_the_linear_amplitude() {
        // Far from resonance with a large mean force the mesh never separates: the response
        // is the linear one about x = 1 + Fm, amplitude Fa Ω²/√((1 − Ω²)² + (2ζΩ)²).
        let (omega, fm, fa) = (0.5, 0.5, 0.05);
        let mut s = run(omega, fm, fa, 0);
        let period = s.get_real(SpurVar::MeshPeriod as u32);
        // Transient: decays as exp(−ζτ); 200 periods of 4π give exp(−125).
        s.do_step(100.0 * period).expect("transient");
        let mut lo = f64::INFINITY;
        let mut hi = f64::NEG_INFINITY;
        for _ in 0..400 {
            s.do_step(period / 400.0).expect("step");
            let x = s.get_real(SpurVar::X as u32);
            lo = lo.min(x);
            hi = hi.max(x);
        }
        let want = s.model().no_impact_amplitude();
        assert!(
            ((hi - lo) / 2.0 - want).abs() < 1e-4 * want.max(1e-3),
            "{} vs {want}",
            (hi - lo) / 2.0
        );
        assert!(((hi + lo) / 2.0 - (1.0 + fm)).abs() < 1e-4);
    }

    #[test]
    fn lyapunov_is_minus_zeta_on_a_linear_period_one_orbit() {
        // In permanent contact with α = 0 the variational equation is v″ + 2ζv′ + v = 0, whose
        // multipliers are a complex pair of modulus e^{−ζT}: λ₁ = −ζ exactly.
        for method in [1, 2] {
            let mut s = run(0.5, 0.5, 0.05, method);
            let period = s.get_real(SpurVar::MeshPeriod as u32);
            s.do_step(20.0 * period).expect("transient");
            let (a, b) = (
                s.get_real(SpurVar::LyapunovSum as u32),
                s.get_real(SpurVar::LyapunovTime as u32),
            );
            s.do_step(100.0 * period).expect("window");
            let l = (s.get_real(SpurVar::LyapunovSum as u32) - a)
                / (s.get_real(SpurVar::LyapunovTime as u32) - b);
            assert!((l + 0.05).abs() < 1e-3, "method {method}: λ1 = {l}");
        }
    }
}
