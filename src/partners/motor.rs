//! The Motor slave: a speed-controlled drive for one shaft of the drivetrain. Input `w`
//! [rad/s], the speed of the shaft end it drives; output `T` [N·m], the drive torque on it.
//! The motor has no inertia of its own (the rotor's belongs to the shaft or pinion it
//! drives).
//!
//! Speed set-point, a ramp (the run-up):
//!
//! ```text
//! w_ref(t) = w_start                                               t ≤ t_ramp_start
//!          = w_start + (w_end − w_start)(t − t_ramp_start)/(t_ramp_end − t_ramp_start)
//!          = w_end                                                 t ≥ t_ramp_end
//! ```
//!
//! PI speed controller with a first-order torque lag and a torque limit:
//!
//! ```text
//! e = w_ref − w,   u = Kp e + I,   I′ = Ki e   (held while u is beyond ±T_max and e drives
//!                                               it further: no wind-up)
//! T′ = (clip(u, −T_max, T_max) − T)/T_lag
//! ```
//!
//! The start value of `T` is the torque at the start time, and the integral part `I` starts
//! there too, so a drive started at its balanced torque with w = w_start starts in
//! equilibrium. Within a communication step the input is held and the two states are
//! integrated with the classical Runge–Kutta method in equal substeps of at most T_lag/8.
//!
//! Model Exchange: the state vector is (I, T) with the derivatives (I′, T′) above, at the
//! time the importer sets. No event indicators: the field is continuous in the state and
//! the time except where the anti-wind-up hold switches I′ between Ki e and 0 (u crossing
//! ±T_max), a jump of one rate that an adaptive solver passes by shortening its step
//! (the torque T stays continuous and the hold is only a guard against wind-up); the kinks
//! of the clip and of the ramp's corners are continuous.
#![forbid(unsafe_code)]

use super::{rk4, substeps};
use crate::model_table;
use crate::slave::{Slave, SlaveError};
use crate::variables::{
    derivative, real_input, real_output, real_param, Bound, ModelInfo, NoRecorder, Range,
    Variability::Fixed, Variable, NO_RECORDER_NAMES,
};

const SPEED: Range = Range::closed(-1e6, 1e6);

model_table! {
    /// Value references of Motor.
    enum MotorVar for MotorSlave, snapshot ();
    @ 1 {
        WStart = real_param("w_start", 1088.68, Some("rad/s"), Fixed, SPEED, "Speed set-point before the ramp"),
            field |s| s.w_start;
        WEnd = real_param("w_end", 1507.40, Some("rad/s"), Fixed, SPEED, "Speed set-point after the ramp"),
            field |s| s.w_end;
        TRampStart = real_param("t_ramp_start", 0.05, Some("s"), Fixed, Range::NON_NEGATIVE, "Start of the set-point ramp"),
            field |s| s.t_ramp_start;
        TRampEnd = real_param("t_ramp_end", 2.05, Some("s"), Fixed, Range::NON_NEGATIVE, "End of the set-point ramp (>= t_ramp_start)"),
            field |s| s.t_ramp_end;
        Kp = real_param("Kp", 2.0, Some("N.m.s/rad"), Fixed, Range::NON_NEGATIVE, "Proportional gain of the speed controller"),
            field |s| s.kp;
        Ki = real_param("Ki", 40.0, Some("N.m/rad"), Fixed, Range::NON_NEGATIVE, "Integral gain of the speed controller"),
            field |s| s.ki;
        TLag = real_param("T_lag", 2e-3, Some("s"), Fixed, Range::POSITIVE, "Time constant of the first-order torque lag"),
            field |s| s.t_lag;
        TMax = real_param("T_max", 1000.0, Some("N.m"), Fixed, Range { min: Bound::Exclusive(0.0), max: Bound::Inclusive(1e9) }, "Torque limit |T| <= T_max"),
            field |s| s.t_max;
    }
    @ 20 {
        W = real_input("w", 1088.68, Some("rad/s"), "Speed of the driven shaft end"),
            field |s| s.w;
    }
    @ 30 {
        T = real_output("T", Some(400.0), Some("N.m"), "Drive torque on the shaft; its start value is the torque at the start time"),
            get |s| s.y[1], field |s| s.start_torque;
        WRef = real_output("w_ref", None, Some("rad/s"), "Speed set-point at the current time"),
            get |s| s.set_point(s.t);
        I = real_output("I", None, Some("N.m"), "Integral part of the PI controller"),
            get |s| s.y[0];
    }
    // Model Exchange: the derivatives of the states (the state vector is I, T).
    @ 40 {
        DerI = derivative("der(I)", MotorVar::I as u32, Some("N.m/s"), "Time derivative of I (Ki e, or 0 while the anti-wind-up hold is on)"),
            get |s| s.rates(s.t, &s.y)[0];
        DerT = derivative("der(T)", MotorVar::T as u32, Some("N.m/s"), "Time derivative of T, (clip(u, -T_max, T_max) - T)/T_lag"),
            get |s| s.rates(s.t, &s.y)[1];
    }
    // Whether the instance is one of Model Exchange (saved, so a restored state keeps it).
    state |s| s.model_exchange;
    state |s| s.t;
    state |s| s.y[0];
    state |s| s.y[1];
    state |s| s.initialized;
    state |s| s.start_time;
    recorder |_s| NoRecorder, @ 1001, names NO_RECORDER_NAMES, descriptions [""];
}

/// Every Motor variable, in ascending value references.
pub static MOTOR_VARIABLES: &[Variable] = &ALL_VARIABLES;

/// The Motor model description.
pub static MOTOR_INFO: ModelInfo = ModelInfo {
    identifier: "Motor",
    description: "Speed-controlled motor: PI speed controller (no wind-up) on a set-point ramp, first-order torque lag, torque limit; input shaft speed w, output drive torque T; drivetrain partner of CombiningGear",
    variables: MOTOR_VARIABLES,
    default_experiment: (0.0, 0.1, 1e-3),
    event_indicators: &[],
    model_exchange: true,
};

/// The Motor slave.
#[derive(Debug, Clone)]
pub struct MotorSlave {
    w_start: f64,
    w_end: f64,
    t_ramp_start: f64,
    t_ramp_end: f64,
    kp: f64,
    ki: f64,
    t_lag: f64,
    t_max: f64,
    w: f64,
    start_torque: f64,
    start_time: f64,
    /// Time `[s]`.
    t: f64,
    /// State: the integral part I and the torque T `[N·m]`.
    y: [f64; 2],
    initialized: bool,
    model_exchange: bool,
}

impl Default for MotorSlave {
    fn default() -> Self {
        Self::new()
    }
}

impl MotorSlave {
    /// A slave with the start values of the table.
    pub fn new() -> Self {
        let mut s = Self {
            w_start: 0.0,
            w_end: 0.0,
            t_ramp_start: 0.0,
            t_ramp_end: 0.0,
            kp: 0.0,
            ki: 0.0,
            t_lag: 1.0,
            t_max: 1.0,
            w: 0.0,
            start_torque: 0.0,
            start_time: 0.0,
            t: 0.0,
            y: [0.0; 2],
            initialized: false,
            model_exchange: false,
        };
        MotorVar::apply_starts(&mut s);
        s.start_state();
        s
    }

    fn start_state(&mut self) {
        self.t = self.start_time;
        self.y = [self.start_torque, self.start_torque];
    }

    /// w_ref(t) `[rad/s]`.
    pub fn set_point(&self, t: f64) -> f64 {
        if t <= self.t_ramp_start {
            self.w_start
        } else if t >= self.t_ramp_end {
            self.w_end
        } else {
            let f = (t - self.t_ramp_start) / (self.t_ramp_end - self.t_ramp_start);
            self.w_start + (self.w_end - self.w_start) * f
        }
    }

    /// (I′, T′) at time `t` for the state `y` = (I, T) and the held input.
    fn rates(&self, t: f64, y: &[f64; 2]) -> [f64; 2] {
        let e = self.set_point(t) - self.w;
        let u = self.kp * e + y[0];
        let limit = self.t_max;
        let winding_up = (u > limit && e > 0.0) || (u < -limit && e < 0.0);
        let di = if winding_up { 0.0 } else { self.ki * e };
        [di, (u.clamp(-limit, limit) - y[1]) / self.t_lag]
    }

    fn step_count(&self, h: f64) -> Result<u64, String> {
        substeps(h, self.t_lag / 8.0, "T_lag/8")
    }
}

impl Slave for MotorSlave {
    fn info(&self) -> &'static ModelInfo {
        &MOTOR_INFO
    }

    fn after_set(&mut self, _vr: u32) {
        if !self.initialized {
            self.start_state();
        }
    }

    fn set_start_time(&mut self, start_time: f64) {
        self.start_time = start_time;
    }

    fn initialize(&mut self) -> Result<(), SlaveError> {
        if self.t_ramp_end < self.t_ramp_start {
            return Err(SlaveError::Inconsistent(format!(
                "t_ramp_end = {} is before t_ramp_start = {}",
                self.t_ramp_end, self.t_ramp_start
            )));
        }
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
        let t0 = self.t;
        let mut y = self.y;
        for k in 0..n {
            y = rk4(|t, y| self.rates(t, y), t0 + k as f64 * hs, &y, hs);
        }
        if !(y[0].is_finite() && y[1].is_finite()) {
            return Err(SlaveError::Diverged {
                detail: format!(
                    "the controller state I = {}, T = {} is not finite",
                    y[0], y[1]
                ),
            });
        }
        self.y = y;
        self.t = t0 + h;
        Ok(())
    }

    fn check_decoded(&self) -> Result<(), SlaveError> {
        if !(self.t.is_finite() && self.start_time.is_finite()) {
            return Err(SlaveError::Decode("non-finite motor time".into()));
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

/// Motor in Model Exchange: state `[I, T]` `[N·m]`, no event indicators (see the module
/// documentation), the time from the importer.
impl crate::me::ModelExchange for MotorSlave {
    fn enter_model_exchange(&mut self) {
        self.model_exchange = true;
    }

    fn is_model_exchange(&self) -> bool {
        self.model_exchange
    }

    fn set_time(&mut self, time: f64) {
        self.t = time;
    }

    fn continuous_states(&self, x: &mut [f64]) {
        x.copy_from_slice(&self.y);
    }

    fn check_continuous_states(&self, x: &[f64]) -> Result<(), String> {
        if let Some(i) = x.iter().position(|v| !v.is_finite()) {
            let name = MOTOR_INFO.states().nth(i).map_or("?", |(s, _)| s.name);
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
        dx.copy_from_slice(&self.rates(self.t, &self.y));
    }

    fn event_indicators(&self, _z: &mut [f64]) {}

    /// The torque limit for both (I and T are torques of the order of T_max).
    fn nominals(&self, x: &mut [f64]) {
        x.fill(self.t_max);
    }

    /// The Jacobian of (I′, T′) in (I, T) and the input w, on the branch the current state
    /// is on: I′ = Ki e off the hold (0 on it), T′ = (u − T)/T_lag inside the limit
    /// (|u| ≤ T_max, the inside slope at the limit itself) and −T/T_lag beyond it.
    fn directional_derivative(&self, dx: &[f64], du: &[(u32, f64)], out: &mut [f64]) {
        let dw: f64 = du
            .iter()
            .filter(|(vr, _)| *vr == MotorVar::W as u32)
            .map(|(_, d)| d)
            .sum();
        let e = self.set_point(self.t) - self.w;
        let u = self.kp * e + self.y[0];
        let limit = self.t_max;
        let winding_up = (u > limit && e > 0.0) || (u < -limit && e < 0.0);
        let de = -dw;
        out[0] = if winding_up { 0.0 } else { self.ki * de };
        let d_clip = if u.abs() <= limit {
            self.kp * de + dx[0]
        } else {
            0.0
        };
        out[1] = (d_clip - dx[1]) / self.t_lag;
    }

    fn jacobian_inputs(&self) -> &'static [u32] {
        &[MotorVar::W as u32]
    }

    fn check_model_exchange(&self) -> Result<(), String> {
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn motor(settings: &[(MotorVar, f64)]) -> MotorSlave {
        crate::variables::initialized_with(settings)
    }

    #[test]
    fn every_row_reads_its_type_and_has_a_field_exactly_when_settable() {
        crate::variables::check_table::<MotorVar>();
    }

    #[test]
    fn open_loop_torque_follows_the_lagged_pi_command_exactly() {
        // A shaft held at w below a constant set-point: e constant, u = Kp e + T0 + Ki e t, and
        // the lag's answer to that ramp is
        // T(t) = a + b t − b T_lag + (T0 − a + b T_lag) e^(−t/T_lag), a = Kp e + T0, b = Ki e.
        let (w_ref, w, t0, kp, ki, lag) = (100.0, 90.0, 50.0, 2.0, 40.0, 2e-3);
        let mut s = motor(&[
            (MotorVar::WStart, w_ref),
            (MotorVar::WEnd, w_ref),
            (MotorVar::W, w),
            (MotorVar::T, t0),
            (MotorVar::Kp, kp),
            (MotorVar::Ki, ki),
            (MotorVar::TLag, lag),
        ]);
        let (e, h) = (w_ref - w, 1e-3);
        let (a, b) = (kp * e + t0, ki * e);
        let mut worst: f64 = 0.0;
        for k in 1..=50 {
            s.do_step(h).expect("step");
            let t = k as f64 * h;
            let want = a + b * t - b * lag + (t0 - a + b * lag) * (-t / lag).exp();
            worst = worst.max((s.get_real(MotorVar::T as u32) - want).abs());
            let i = s.get_real(MotorVar::I as u32);
            assert!(
                (i - (t0 + b * t)).abs() < 1e-9,
                "I = {i} is the ramp {}",
                t0 + b * t
            );
        }
        println!("motor open loop: largest |T − analytic| = {worst:.3e} N·m");
        // RK4 at T_lag/8: measured 1.6e-5 N·m of a 20 N·m transient.
        assert!(worst < 5e-5, "largest |T − analytic| = {worst} N·m");
    }

    #[test]
    fn a_torque_beyond_the_limit_saturates_without_windup() {
        let mut s = motor(&[
            (MotorVar::WStart, 100.0),
            (MotorVar::WEnd, 200.0),
            (MotorVar::TRampStart, 0.1),
            (MotorVar::TRampEnd, 0.2),
            (MotorVar::TMax, 500.0),
            (MotorVar::T, 50.0),
            (MotorVar::W, 100.0),
        ]);
        for _ in 0..50 {
            s.do_step(1e-3).expect("step");
        }
        assert!((s.get_real(MotorVar::T as u32) - 50.0).abs() < 1e-12);
        s.set_real(MotorVar::W as u32, 0.0);
        for _ in 0..250 {
            s.do_step(1e-3).expect("step");
        }
        assert_eq!(s.get_real(MotorVar::WRef as u32), 200.0);
        assert!((s.get_real(MotorVar::T as u32) - 500.0).abs() < 5e-7);
        s.set_real(MotorVar::W as u32, 210.0);
        s.do_step(20e-3).expect("step");
        assert!(s.get_real(MotorVar::T as u32) < 490.0);
    }

    #[test]
    fn a_ramp_ending_before_it_starts_is_refused_by_name() {
        let mut s = MotorSlave::new();
        s.set_real(MotorVar::TRampStart as u32, 0.2);
        s.set_real(MotorVar::TRampEnd as u32, 0.1);
        let e = s.initialize().unwrap_err().to_string();
        assert_eq!(e, "t_ramp_end = 0.1 is before t_ramp_start = 0.2");
    }
}
