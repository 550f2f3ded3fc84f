//! The Load slave: the speed-dependent load torque on the gear of the drivetrain,
//!
//! ```text
//! TL = T0 + c1 w + c2 w |w|    [N·m]
//! ```
//!
//! from the gear speed `w` [rad/s]: a constant part (friction, the driven machine's base
//! load), viscous drag and quadratic drag (a fan, a propeller, a rotor). No state: the output
//! is the torque at the current input (at a communication point, that of the input held over
//! the step that ended there).
//!
//! Model Exchange: no continuous states and no event indicators. The importer sets the time
//! and the input, and reads the torque at that input: the same function as in
//! Co-Simulation, evaluated at every call instead of at the communication points. The
//! curve is continuous (its slope c1 + 2 c2 |w| too), so nothing needs an event.
#![forbid(unsafe_code)]

use crate::model_table;
use crate::slave::{Slave, SlaveError};
use crate::variables::{
    real_input, real_output, real_param, ModelInfo, NoRecorder, Range, Variability::Fixed,
    Variable, NO_RECORDER_NAMES,
};

const COEFFICIENT: Range = Range::closed(-1e7, 1e7);

model_table! {
    /// Value references of Load.
    enum LoadVar for LoadSlave, snapshot ();
    @ 1 {
        T0 = real_param("T0", 1631.30, Some("N.m"), Fixed, COEFFICIENT, "Constant load torque"),
            field |s| s.t0;
        C1 = real_param("c1", 0.0, Some("N.m.s/rad"), Fixed, COEFFICIENT, "Viscous drag coefficient"),
            field |s| s.c1;
        C2 = real_param("c2", 5.0056e-3, Some("N.m.s2/rad2"), Fixed, COEFFICIENT, "Quadratic drag coefficient"),
            field |s| s.c2;
    }
    @ 10 {
        W = real_input("w", 373.73, Some("rad/s"), "Gear speed"),
            field |s| s.w;
    }
    @ 20 {
        TL = real_output("TL", None, Some("N.m"), "Load torque on the gear, TL = T0 + c1 w + c2 w |w|"),
            get |s| s.torque();
    }
    // Whether the instance is one of Model Exchange (saved, so a restored state keeps it).
    state |s| s.model_exchange;
    state |s| s.initialized;
    recorder |_s| NoRecorder, @ 1001, names NO_RECORDER_NAMES, descriptions [""];
}

/// Every Load variable, in ascending value references.
pub static LOAD_VARIABLES: &[Variable] = &ALL_VARIABLES;

/// The Load model description.
pub static LOAD_INFO: ModelInfo = ModelInfo {
    identifier: "Load",
    description: "Load torque on a shaft from its speed: TL = T0 + c1 w + c2 w |w| (constant, viscous and quadratic drag); drivetrain partner of CombiningGear",
    variables: LOAD_VARIABLES,
    default_experiment: (0.0, 1.0, 1e-3),
    event_indicators: &[],
    model_exchange: true,
};

/// The Load slave.
#[derive(Debug, Clone)]
pub struct LoadSlave {
    t0: f64,
    c1: f64,
    c2: f64,
    w: f64,
    initialized: bool,
    model_exchange: bool,
}

impl Default for LoadSlave {
    fn default() -> Self {
        Self::new()
    }
}

impl LoadSlave {
    /// A slave with the start values of the table.
    pub fn new() -> Self {
        let mut s = Self {
            t0: 0.0,
            c1: 0.0,
            c2: 0.0,
            w: 0.0,
            initialized: false,
            model_exchange: false,
        };
        LoadVar::apply_starts(&mut s);
        s
    }

    /// TL [N·m] at the current input w.
    pub fn torque(&self) -> f64 {
        self.t0 + self.c1 * self.w + self.c2 * self.w * self.w.abs()
    }
}

impl Slave for LoadSlave {
    fn info(&self) -> &'static ModelInfo {
        &LOAD_INFO
    }

    fn initialize(&mut self) -> Result<(), SlaveError> {
        self.initialized = true;
        Ok(())
    }

    fn check_step(&self, _h: f64) -> Result<(), String> {
        Ok(())
    }

    fn do_step(&mut self, _h: f64) -> Result<(), SlaveError> {
        // The torque of the held input; the instance's set checks keep it finite.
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

/// Load in Model Exchange: an empty state vector and no event indicators; TL is read at the
/// input the importer set (the instance checks every set, so TL stays finite). The time is
/// not needed (the curve does not depend on it) and no directional derivative is declared,
/// since there is no state derivative to differentiate.
impl crate::me::ModelExchange for LoadSlave {
    fn enter_model_exchange(&mut self) {
        self.model_exchange = true;
    }

    fn is_model_exchange(&self) -> bool {
        self.model_exchange
    }

    fn continuous_states(&self, _x: &mut [f64]) {}

    fn check_continuous_states(&self, _x: &[f64]) -> Result<(), String> {
        Ok(())
    }

    fn set_continuous_states(&mut self, _x: &[f64]) {}

    fn derivatives(&self, _dx: &mut [f64]) {}

    fn event_indicators(&self, _z: &mut [f64]) {}

    fn nominals(&self, _x: &mut [f64]) {}

    fn directional_derivative(&self, _dx: &[f64], _du: &[(u32, f64)], _out: &mut [f64]) {}

    fn jacobian_inputs(&self) -> &'static [u32] {
        &[]
    }

    fn check_model_exchange(&self) -> Result<(), String> {
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_row_reads_its_type_and_has_a_field_exactly_when_settable() {
        crate::variables::check_table::<LoadVar>();
    }

    #[test]
    fn the_torque_curve_is_constant_plus_linear_plus_quadratic() {
        let mut s = LoadSlave::new();
        for (vr, x) in [
            (LoadVar::T0, 100.0),
            (LoadVar::C1, 0.5),
            (LoadVar::C2, 0.01),
        ] {
            s.set_real(vr as u32, x);
        }
        s.initialize().expect("initialize");
        for w in [20.0, 50.0, 0.0, -30.0] {
            s.set_real(LoadVar::W as u32, w);
            s.do_step(1e-3).expect("step");
            let want = 100.0 + 0.5 * w + 0.01 * w * f64::abs(w);
            assert_eq!(s.get_real(LoadVar::TL as u32), want, "w = {w}");
        }
        // The defaults balance the gear at the run-up's start speed: 2330.43 N·m.
        let d = LoadSlave::new();
        assert!((d.torque() - 2330.43).abs() < 0.05, "{}", d.torque());
    }
}
