//! CombiningGear in Model Exchange: the 25 states of the reduced model (model.md §6–7) as
//! the importer's state vector, their time derivatives and the four backlash boundaries
//! Δₖ ∓ b as event indicators.
#![forbid(unsafe_code)]

use super::{GearSlave, GearVar, GEAR_INFO};
use crate::me::ModelExchange;
use crate::model::{state, LoadDirection, NY};
use crate::solver::OdeSystem;

/// The event indicators, in the order of `fmi2GetEventIndicators`.
pub const EVENT_INDICATORS: &[&str] = &[
    "delta13 - b: mesh 1-3 enters or leaves drive-side contact",
    "delta13 + b: mesh 1-3 enters or leaves back-side contact",
    "delta23 - b: mesh 2-3 enters or leaves drive-side contact",
    "delta23 + b: mesh 2-3 enters or leaves back-side contact",
];

impl GearSlave {
    /// The time derivative `[1/s]` of state `k` at the current state: ωₙ times dz/dτ.
    pub(super) fn derivative(&self, k: usize) -> f64 {
        let mut f = [0.0; NY];
        self.model.rhs(&self.state(), &mut f);
        self.model.derived.omega_n * f[k]
    }

    /// Checks a set in Model Exchange: the switches of the shared numerics, the energy
    /// balance and the ensemble need the FMU's own stepper.
    pub(super) fn check_model_exchange_set(&self, vr: u32, value: f64) -> Result<(), String> {
        let Some(v) = GEAR_INFO.variable(vr) else {
            return Ok(());
        };
        crate::me::check_numerics_set(&self.numerics, Some("energy_balance"), v.name, value)?;
        let ensemble = (vr == GearVar::EnsembleSize as u32 && value != 1.0)
            || ((GearVar::MemberVr1 as u32..=GearVar::MemberVr4 as u32).contains(&vr)
                && value != 0.0);
        if ensemble {
            return Err(format!(
                "{} = {value}: ensembles are integrated in lockstep by the FMU's own stepper, which Model Exchange does not run; allowed in Model Exchange: {}",
                v.name,
                if vr == GearVar::EnsembleSize as u32 { "1" } else { "0" }
            ));
        }
        Ok(())
    }
}

impl ModelExchange for GearSlave {
    fn enter_model_exchange(&mut self) {
        self.model_exchange = true;
    }

    fn is_model_exchange(&self) -> bool {
        self.model_exchange
    }

    fn continuous_states(&self, x: &mut [f64]) {
        x.copy_from_slice(&self.engine.z[..NY]);
    }

    fn check_continuous_states(&self, x: &[f64]) -> Result<(), String> {
        let mut y = [0.0; NY];
        y.copy_from_slice(x);
        if let Some(i) = y.iter().position(|v| !v.is_finite()) {
            let name = GEAR_INFO.states().nth(i).map_or("?", |(s, _)| s.name);
            return Err(format!("x[{i}] ({name}) = {} is not finite", y[i]));
        }
        let p = self.model.snapshot(&y);
        let mut outputs = p
            .force
            .iter()
            .chain(&p.w)
            .chain(&p.translations)
            .chain(&p.theta)
            .chain([&p.mesh_frequency, &p.energy]);
        let mut f = [0.0; NY];
        self.model.rhs(&y, &mut f);
        let wn = self.model.derived.omega_n;
        let finite = outputs.all(|v| v.is_finite()) && f.iter().all(|v| (wn * v).is_finite());
        if finite {
            Ok(())
        } else {
            Err("with this state an output (a force, speed, translation, angle, the energy or a derivative) would not be a finite number".into())
        }
    }

    fn set_continuous_states(&mut self, x: &[f64]) {
        self.engine.z[..NY].copy_from_slice(x);
    }

    fn derivatives(&self, dx: &mut [f64]) {
        let mut f = [0.0; NY];
        self.model.rhs(&self.state(), &mut f);
        let wn = self.model.derived.omega_n;
        for (d, v) in dx.iter_mut().zip(f) {
            *d = wn * v;
        }
    }

    fn event_indicators(&self, z: &mut [f64]) {
        let b = self.params.b;
        let y = &self.engine.z;
        z.copy_from_slice(&[
            y[state::D13] - b,
            y[state::D13] + b,
            y[state::D23] - b,
            y[state::D23] + b,
        ]);
    }

    fn nominals(&self, x: &mut [f64]) {
        // Dimensionless states of order 1 (deflections in units of bc, angles in rad).
        x.fill(1.0);
    }

    /// ωₙ times the Jacobian of the reduced field ([`crate::model::ReducedGear::jacobian_times`]):
    /// constant in the oscillatory columns within a contact mode, the φ and θ₃′ columns
    /// analytic; at Δₖ = ±b the gap's slope (the derivative from inside the backlash).
    fn directional_derivative(&self, dx: &[f64], du: &[(u32, f64)], out: &mut [f64]) {
        let mut v = [0.0; NY];
        v.copy_from_slice(dx);
        let mut dt = LoadDirection::default();
        for &(vr, d) in du {
            match vr {
                x if x == GearVar::T1 as u32 => dt.t1 += d,
                x if x == GearVar::T2 as u32 => dt.t2 += d,
                x if x == GearVar::TL as u32 => dt.tl += d,
                _ => {}
            }
        }
        let mut jv = [0.0; NY];
        self.model.jacobian_times(&self.state(), &v, dt, &mut jv);
        let wn = self.model.derived.omega_n;
        for (o, j) in out.iter_mut().zip(jv) {
            *o = wn * j;
        }
    }

    fn jacobian_inputs(&self) -> &'static [u32] {
        &[GearVar::T1 as u32, GearVar::T2 as u32, GearVar::TL as u32]
    }

    fn check_model_exchange(&self) -> Result<(), String> {
        crate::me::check_numerics(&self.numerics, Some("energy_balance"))?;
        if self.ensemble_mode() {
            return Err(format!(
                "ensemble_size = {} with override slots {:?}: ensembles are integrated in lockstep by the FMU's own stepper, which Model Exchange does not run; allowed in Model Exchange: ensemble_size = 1, member_vr[j] = 0",
                self.ensemble_size, self.member_vr
            ));
        }
        Ok(())
    }
}
