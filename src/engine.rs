//! The trajectory engine shared by the slaves: a reference trajectory, an optional
//! companion in the extra slots of the augmented state — a perturbation for the largest
//! Lyapunov exponent (model.md §11, paper eqs. 23–28) or running integrals of the model's
//! power terms (an energy balance) — and an optional Poincaré recorder that samples once
//! per mesh period.
//!
//! Model-agnostic (it sees only [`Dynamics`]) and FMI-free.
#![forbid(unsafe_code)]

use crate::slave::{Reader, SlaveError, Writer};
use crate::solver::{Integrator, OdeSystem, SolverError, SolverSettings};
use crate::variational::{Sensitivity, Variational};
use std::f64::consts::TAU;

/// How the largest Lyapunov exponent is computed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LyapunovMethod {
    /// Two trajectories separated by L₀, renormalised back to L₀ after every accepted
    /// step (the paper's method).
    TwoTrajectory,
    /// The tangent-linear (variational) equation, renormalised to 1 after every step.
    Variational,
}

impl LyapunovMethod {
    /// From the FMI parameter `lyapunov`: 0 off, 1 two-trajectory, 2 variational.
    pub fn from_code(code: i32) -> Option<Self> {
        match code {
            1 => Some(Self::TwoTrajectory),
            2 => Some(Self::Variational),
            _ => None,
        }
    }
}

/// What the engine carries in the companion slots beside the reference.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Companion {
    /// A perturbation for the largest Lyapunov exponent.
    Lyapunov(LyapunovMethod),
    /// The running integrals of [`Dynamics::integrals`].
    Integrals,
}

/// Values kept per Poincaré sample.
pub const SAMPLE_WIDTH: usize = 4;
/// Samples the recorder keeps (those of the last communication step, at most this many).
pub const RECORDER_CAPACITY: usize = 128;

/// What the engine needs of a model with `N` states whose first `NA − N` are the
/// oscillatory ones the Lyapunov perturbation lives on.
pub trait Dynamics<const N: usize, const NA: usize>: OdeSystem<N> {
    /// The reference with a second trajectory's oscillatory states.
    type Pair<'a>: OdeSystem<NA>
    where
        Self: 'a;
    /// The reference with a tangent vector of the oscillatory states.
    type Tangent<'a>: OdeSystem<NA>
    where
        Self: 'a;

    /// The two-trajectory system.
    fn pair(&self) -> Self::Pair<'_>;
    /// The variational system.
    fn tangent(&self) -> Self::Tangent<'_>;

    /// The reference with running integrals in the companion slots (they start at 0 and
    /// are never renormalised); a model without any returns [`NoIntegrals`].
    type Integrals<'a>: OdeSystem<NA>
    where
        Self: 'a;
    /// The system with integrals.
    fn integrals(&self) -> Self::Integrals<'_>;

    /// Keeps angles of the reference state in range after every accepted step.
    fn normalize(&self, y: &mut [f64]);

    /// Rate dϑ/dτ of the sampling clock: the nominal dimensionless mesh frequency ω.
    fn sample_rate(&self) -> f64;

    /// The values recorded at a Poincaré sample.
    fn sample(&self, y: &[f64]) -> [f64; SAMPLE_WIDTH];

    /// Integrates the reference `y` with the variational block `block` (laid out as
    /// [`crate::variational::block_len`] says, for the `NA − N` oscillatory states) over
    /// `span`: the fundamental matrix by the piecewise Jacobian of each contact mode and,
    /// with `sensitivity`, the derivative with respect to its parameter. Calls
    /// `observe(block, h)` after every accepted piece of length `h`, the reference's
    /// angles already normalised.
    #[allow(clippy::too_many_arguments)]
    fn advance_variational(
        &self,
        integrator: &mut Integrator,
        y: &mut [f64; N],
        block: &mut [f64],
        sensitivity: Option<&Sensitivity<Self>>,
        span: f64,
        settings: &SolverSettings,
        observe: &mut dyn FnMut(&mut [f64], f64),
    ) -> Result<(), SolverError>
    where
        Self: Sized;
}

/// [`Dynamics::advance_variational`] for a variational system `sys` of `NV` states (the
/// reference's `N`, then the block): copies in, integrates, copies out.
#[allow(clippy::too_many_arguments)]
pub fn advance_block<const N: usize, const NV: usize, S: OdeSystem<NV>>(
    sys: &S,
    integrator: &mut Integrator,
    y: &mut [f64; N],
    block: &mut [f64],
    span: f64,
    settings: &SolverSettings,
    normalize: impl Fn(&mut [f64]),
    observe: &mut dyn FnMut(&mut [f64], f64),
) -> Result<(), SolverError> {
    let mut z = [0.0; NV];
    z[..N].copy_from_slice(y);
    z[N..].copy_from_slice(block);
    let result = integrator.advance(sys, &mut z, span, settings, |z, h| {
        normalize(z);
        observe(&mut z[N..], h);
    });
    y.copy_from_slice(&z[..N]);
    block.copy_from_slice(&z[N..]);
    result
}

/// The augmented system of a model that carries no integrals: the model on the reference
/// slots `0..N`, the companion slots `N..NA` constant.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NoIntegrals<'a, M, const N: usize, const NA: usize>(pub &'a M);

impl<M: OdeSystem<N>, const N: usize, const NA: usize> OdeSystem<NA> for NoIntegrals<'_, M, N, NA> {
    fn rhs(&self, y: &[f64; NA], dy: &mut [f64; NA]) {
        let head: [f64; N] = std::array::from_fn(|i| y[i]);
        let mut dhead = [0.0; N];
        self.0.rhs(&head, &mut dhead);
        dy[..N].copy_from_slice(&dhead);
        dy[N..].fill(0.0);
    }

    fn switch_count(&self) -> usize {
        self.0.switch_count()
    }

    fn switches(&self, y: &[f64; NA], f: &[f64; NA], value: &mut [f64], rate: &mut [f64]) {
        let head: [f64; N] = std::array::from_fn(|i| y[i]);
        let fhead: [f64; N] = std::array::from_fn(|i| f[i]);
        self.0.switches(&head, &fhead, value, rate);
    }
}

/// A reference trajectory with its companion (perturbation or integrals), Lyapunov sums
/// and recorder.
#[derive(Debug, Clone, PartialEq)]
pub struct Engine<const N: usize, const NA: usize> {
    /// Reference state in `0..N`; in `N..NA` the companion: the perturbation (second
    /// trajectory's oscillatory states, or tangent vector) or the running integrals (0 when
    /// there is neither).
    pub z: [f64; NA],
    /// Σ ln(Lᵢ/L₀) `[-]`.
    pub lyapunov_sum: f64,
    /// Dimensionless time covered by the sum `[-]`.
    pub lyapunov_time: f64,
    /// Stepper state.
    pub integrator: Integrator,
    /// Phase of the sampling clock ϑ ∈ [0, 2π): a sample is taken when it reaches 2π.
    pub sample_phase: f64,
    /// Samples taken in the last call to [`Engine::advance`] (the last
    /// [`RECORDER_CAPACITY`] of them, oldest first).
    pub samples: Vec<[f64; SAMPLE_WIDTH]>,
    /// How many samples the last call took in all (may exceed the capacity).
    pub samples_taken: u64,
    /// The variational companion (monodromy matrix of the last step, parameter derivative,
    /// Lyapunov spectrum), once `monodromy` or `lyapunov = 3` asked for it.
    pub variational: Option<Box<Variational>>,
}

/// Two points of the sampling clock closer than this fraction of a period are one.
pub(crate) const SAMPLE_SNAP: f64 = 1e-9;

impl<const N: usize, const NA: usize> Engine<N, NA> {
    /// Dimension of the perturbation.
    pub const P: usize = NA - N;

    /// An engine at state `y0`; the perturbation starts along a fixed direction that has
    /// components on every oscillatory state (so it also leaves any symmetric subspace).
    /// Without a Lyapunov method the companion slots start at 0 (the integrals' start).
    pub fn new(y0: &[f64; N], method: Option<LyapunovMethod>, d0: f64) -> Self {
        let mut z = [0.0; NA];
        z[..N].copy_from_slice(y0);
        let mut engine = Self {
            z,
            lyapunov_sum: 0.0,
            lyapunov_time: 0.0,
            integrator: Integrator::new(),
            sample_phase: 0.0,
            samples: Vec::new(),
            samples_taken: 0,
            variational: None,
        };
        engine.seed_perturbation(method, d0);
        engine
    }

    /// Starts the Lyapunov estimate afresh from the current reference state: the
    /// perturbation along the fixed direction of [`Engine::new`] (at separation `d0` for the
    /// two-trajectory method, of unit length for the variational one), the sums at zero.
    /// Without a method the companion slots are set to 0 (the integrals' start). The
    /// reference trajectory is not touched.
    pub fn seed_perturbation(&mut self, method: Option<LyapunovMethod>, d0: f64) {
        self.z[N..].fill(0.0);
        self.lyapunov_sum = 0.0;
        self.lyapunov_time = 0.0;
        let Some(method) = method else {
            return;
        };
        let p = Self::P;
        let mut v: Vec<f64> = (0..p).map(|i| 1.0 + 0.1 * i as f64).collect();
        if p >= 2 {
            // Alternate signs in the last pair too, so no two components are alike.
            v[p - 1] = -v[p - 1];
        }
        let norm = v.iter().map(|x| x * x).sum::<f64>().sqrt();
        for (i, vi) in v.iter().enumerate() {
            self.z[N + i] = match method {
                LyapunovMethod::TwoTrajectory => self.z[i] + d0 * vi / norm,
                LyapunovMethod::Variational => vi / norm,
            };
        }
    }

    /// Sets the tunable `lyapunov` code of `numerics` to `value`. During a run (`running`),
    /// switched on or to the other method the estimate restarts from the current state (the
    /// reference trajectory goes on untouched); switched off, the sums keep their values.
    pub fn set_lyapunov(&mut self, numerics: &mut Numerics, value: i32, running: bool) {
        let method = LyapunovMethod::from_code(value);
        if running
            && value != numerics.lyapunov
            && numerics.method() == Some(LyapunovMethod::Variational)
        {
            // The variational sum leaves with its tangent's length in it (as it was read).
            settle_tangent(&mut self.z[N..], &mut self.lyapunov_sum);
        }
        if running && value != numerics.lyapunov && method.is_some() {
            self.seed_perturbation(method, numerics.d0);
        }
        if running && value != numerics.lyapunov && value == SPECTRUM {
            self.seed_perturbation(None, numerics.d0);
            self.variational = None;
        }
        numerics.lyapunov = value;
    }

    /// `lyapunov_sum` as the outputs give it, with `method` the one running: for the
    /// variational method the sum of the renormalisations plus ln |v| of the tangent now
    /// (its length since the last one, [`TANGENT_SQUARES`]); otherwise the sum itself.
    pub fn lyapunov_sum_now(&self, method: Option<LyapunovMethod>) -> f64 {
        match (method, tangent_length(&self.z[N..])) {
            (Some(LyapunovMethod::Variational), Some(l)) => self.lyapunov_sum + l.ln(),
            _ => self.lyapunov_sum,
        }
    }

    /// A recorder output: with the recorder's outputs numbered from `base`, `columns`
    /// columns of [`RECORDER_CAPACITY`] each, the value of `vr` (0 past the samples taken,
    /// so outputs stay finite), or None if `vr` is not a recorder output.
    pub fn recorded(&self, vr: u32, base: u32, columns: usize) -> Option<f64> {
        let i = vr.checked_sub(base)? as usize;
        if i >= columns * RECORDER_CAPACITY {
            return None;
        }
        let (j, k) = (i / RECORDER_CAPACITY, i % RECORDER_CAPACITY);
        Some(self.samples.get(k).map_or(0.0, |s| s[j]))
    }

    /// The reference state.
    pub fn state(&self) -> [f64; N] {
        std::array::from_fn(|i| self.z[i])
    }

    /// Advances over `span` of dimensionless time with the companion `numerics` asks for
    /// ([`Numerics::companion`]). With `numerics.record`, the span is cut at the instants
    /// the sampling clock completes a period and the state is sampled there.
    pub fn advance<M: Dynamics<N, NA>>(
        &mut self,
        model: &M,
        span: f64,
        settings: &SolverSettings,
        numerics: &Numerics,
    ) -> Result<(), SolverError> {
        self.advance_with(model, span, settings, numerics, None)
    }

    /// [`Engine::advance`], with the models at a parameter moved up and down for the
    /// parameter derivative of the variational companion (with `monodromy` on).
    pub fn advance_with<M: Dynamics<N, NA>>(
        &mut self,
        model: &M,
        span: f64,
        settings: &SolverSettings,
        numerics: &Numerics,
        sensitivity: Option<&Sensitivity<M>>,
    ) -> Result<(), SolverError> {
        self.samples.clear();
        self.samples_taken = 0;
        if numerics.variational() {
            let v = self
                .variational
                .get_or_insert_with(|| Box::new(Variational::new(Self::P)));
            if numerics.monodromy {
                v.restart();
            }
        }
        let result = self.cut_at_samples(model, span, settings, numerics, sensitivity);
        if numerics.spectrum() {
            self.close_spectrum();
        }
        result
    }

    /// Integrates over `span`, cut at the Poincaré samples when recording.
    fn cut_at_samples<M: Dynamics<N, NA>>(
        &mut self,
        model: &M,
        span: f64,
        settings: &SolverSettings,
        numerics: &Numerics,
        sensitivity: Option<&Sensitivity<M>>,
    ) -> Result<(), SolverError> {
        if !numerics.record {
            return self.integrate(model, span, settings, numerics, sensitivity);
        }
        let rate = model.sample_rate();
        let mut remaining = span;
        while remaining > 0.0 {
            let to_sample = (TAU - self.sample_phase) / rate;
            if to_sample <= remaining * (1.0 + SAMPLE_SNAP) {
                // The sample falls inside this span (or on its end, within rounding).
                let piece = if remaining - to_sample < SAMPLE_SNAP * TAU / rate {
                    remaining
                } else {
                    to_sample
                };
                self.integrate(model, piece, settings, numerics, sensitivity)?;
                remaining -= piece;
                self.sample_phase = 0.0;
                self.take_sample(model);
            } else {
                self.integrate(model, remaining, settings, numerics, sensitivity)?;
                self.sample_phase += remaining * rate;
                remaining = 0.0;
            }
        }
        Ok(())
    }

    pub(crate) fn take_sample<M: Dynamics<N, NA>>(&mut self, model: &M) {
        if self.samples.len() == RECORDER_CAPACITY {
            self.samples.remove(0);
        }
        self.samples.push(model.sample(&self.z[..N]));
        self.samples_taken += 1;
    }

    fn integrate<M: Dynamics<N, NA>>(
        &mut self,
        model: &M,
        span: f64,
        settings: &SolverSettings,
        numerics: &Numerics,
        sensitivity: Option<&Sensitivity<M>>,
    ) -> Result<(), SolverError> {
        if span <= 0.0 {
            return Ok(());
        }
        if numerics.variational() {
            return self.integrate_variational(model, span, settings, numerics, sensitivity);
        }
        let d0 = numerics.d0;
        let method = match numerics.companion() {
            None => {
                let mut y = self.state();
                self.integrator
                    .advance(model, &mut y, span, settings, |y, _| model.normalize(y))?;
                self.z[..N].copy_from_slice(&y);
                return Ok(());
            }
            Some(Companion::Integrals) => {
                return self.integrator.advance(
                    &model.integrals(),
                    &mut self.z,
                    span,
                    settings,
                    |z, _| model.normalize(z),
                );
            }
            Some(Companion::Lyapunov(method)) => method,
        };
        match method {
            LyapunovMethod::TwoTrajectory => {
                self.perturbed(model, &model.pair(), span, settings, method, d0)
            }
            LyapunovMethod::Variational => {
                self.perturbed(model, &model.tangent(), span, settings, method, d0)
            }
        }
    }

    /// Integrates the reference with the variational companion; for the spectrum the
    /// columns are re-orthonormalised whenever a mesh period 2π/ω has passed since the last
    /// time (and at the end of each step, [`Engine::close_spectrum`]): over one period the
    /// columns' growth rates differ by far too little to lose orthogonality, and the QR
    /// costs about as much as a substep, so doing it per substep would double the work.
    fn integrate_variational<M: Dynamics<N, NA>>(
        &mut self,
        model: &M,
        span: f64,
        settings: &SolverSettings,
        numerics: &Numerics,
        sensitivity: Option<&Sensitivity<M>>,
    ) -> Result<(), SolverError> {
        let spectrum = numerics.spectrum();
        let period = TAU / model.sample_rate();
        let mut y = self.state();
        let v = self
            .variational
            .get_or_insert_with(|| Box::new(Variational::new(Self::P)));
        let Variational {
            dim,
            block,
            sums,
            since_qr,
        } = &mut **v;
        let dim = *dim;
        let mut time = self.lyapunov_time;
        let result = model.advance_variational(
            &mut self.integrator,
            &mut y,
            block,
            sensitivity,
            span,
            settings,
            &mut |block, h| {
                if spectrum {
                    time += h;
                    *since_qr += h;
                    if *since_qr >= period {
                        crate::variational::orthonormalize(block, dim, sums);
                        *since_qr = 0.0;
                    }
                }
            },
        );
        self.z[..N].copy_from_slice(&y);
        self.lyapunov_time = time;
        if spectrum {
            self.lyapunov_sum = sums[0];
        }
        result
    }

    /// Re-orthonormalises the spectrum's columns at the end of a step, so the running sums
    /// cover the whole time they are read with.
    fn close_spectrum(&mut self) {
        if let Some(v) = self.variational.as_mut() {
            if v.since_qr > 0.0 {
                v.orthonormalize();
                self.lyapunov_sum = v.sums[0];
            }
        }
    }

    /// Integrates the augmented system `sys`, renormalising the perturbation after every
    /// accepted step (the variational tangent only outside [`TANGENT_SQUARES`]) and adding
    /// ln(L/L₀) to the sum.
    fn perturbed<M: Dynamics<N, NA>, S: OdeSystem<NA>>(
        &mut self,
        model: &M,
        sys: &S,
        span: f64,
        settings: &SolverSettings,
        method: LyapunovMethod,
        d0: f64,
    ) -> Result<(), SolverError> {
        let (mut sum, mut time) = (self.lyapunov_sum, self.lyapunov_time);
        self.integrator
            .advance(sys, &mut self.z, span, settings, |z, h| {
                model.normalize(z);
                renormalize::<N>(z, h, method, d0, &mut sum, &mut time);
            })?;
        self.lyapunov_sum = sum;
        self.lyapunov_time = time;
        Ok(())
    }

    /// Fails if the reference or perturbation is not finite, or an oscillatory state of the
    /// reference exceeds `limit` in magnitude.
    pub fn check_finite(&self, limit: f64) -> Result<(), SlaveError> {
        if let Some(i) = (0..N).find(|&i| !self.z[i].is_finite()) {
            return Err(SlaveError::Diverged {
                detail: format!("state {i} is {}", self.z[i]),
            });
        }
        if let Some(i) = (0..Self::P).find(|&i| self.z[i].abs() > limit) {
            return Err(SlaveError::Diverged {
                detail: format!(
                    "dimensionless state {i} reached {:e}, beyond {limit:e}",
                    self.z[i]
                ),
            });
        }
        if !(self.lyapunov_sum.is_finite()
            && self.z[N..].iter().all(|v| v.is_finite())
            && self.variational.as_ref().map_or(true, |v| v.is_finite()))
        {
            return Err(SlaveError::Diverged {
                detail: "Lyapunov perturbation is not finite".into(),
            });
        }
        Ok(())
    }

    /// Appends the engine state.
    pub fn encode(&self, w: &mut Writer<'_>) {
        w.f64s(&self.z);
        w.f64s(&[
            self.lyapunov_sum,
            self.lyapunov_time,
            self.integrator.h_next,
            self.sample_phase,
        ]);
        let s = &self.integrator.stats;
        for c in [
            s.rhs_evaluations,
            s.accepted_steps,
            s.rejected_steps,
            s.located_crossings,
            self.samples_taken,
        ] {
            w.u64(c);
        }
        w.u64(self.samples.len() as u64);
        for s in &self.samples {
            w.f64s(s);
        }
    }

    /// Reads what [`Engine::encode`] wrote.
    pub fn decode(r: &mut Reader<'_>) -> Result<Self, SlaveError> {
        let mut z = [0.0; NA];
        r.f64s(&mut z)?;
        let mut e = Self {
            z,
            lyapunov_sum: r.f64()?,
            lyapunov_time: r.f64()?,
            integrator: Integrator::new(),
            sample_phase: 0.0,
            samples: Vec::new(),
            samples_taken: 0,
            variational: None,
        };
        e.integrator.h_next = r.f64()?;
        e.sample_phase = r.f64()?;
        e.integrator.stats.rhs_evaluations = r.u64()?;
        e.integrator.stats.accepted_steps = r.u64()?;
        e.integrator.stats.rejected_steps = r.u64()?;
        e.integrator.stats.located_crossings = r.u64()?;
        e.samples_taken = r.u64()?;
        let n = r.u64()?;
        if n > RECORDER_CAPACITY as u64 {
            return Err(SlaveError::Decode(format!(
                "{n} recorded samples, more than {RECORDER_CAPACITY}"
            )));
        }
        for _ in 0..n {
            let mut s = [0.0; SAMPLE_WIDTH];
            r.f64s(&mut s)?;
            e.samples.push(s);
        }
        if !(0.0..TAU).contains(&e.sample_phase) || !e.z.iter().all(|v| v.is_finite()) {
            return Err(SlaveError::Decode("engine state out of range".into()));
        }
        // What a step can leave: finite sums over a non-negative time, a non-negative next
        // step size, finite samples (a forged payload could hold anything).
        let finite = [e.lyapunov_sum, e.lyapunov_time, e.integrator.h_next]
            .iter()
            .chain(e.samples.iter().flatten())
            .all(|v| v.is_finite());
        if !finite || e.lyapunov_time < 0.0 || e.integrator.h_next < 0.0 {
            return Err(SlaveError::Decode(
                "Lyapunov sums, step size or samples out of range".into(),
            ));
        }
        Ok(e)
    }

    /// Appends the variational companion (the slaves write it after everything else).
    pub fn encode_variational(&self, w: &mut Writer<'_>) {
        Variational::encode(self.variational.as_deref(), w);
    }

    /// Reads what [`Engine::encode_variational`] wrote.
    pub fn decode_variational(&mut self, r: &mut Reader<'_>) -> Result<(), SlaveError> {
        self.variational = Variational::decode(r, Self::P)?.map(Box::new);
        Ok(())
    }

    /// Fails unless the reference state is one a step leaves: its angles normalised by
    /// `model` (a decoded state with a mesh phase outside [0, 2π) was not saved by the FMU).
    pub fn check_normalized<M: Dynamics<N, NA>>(&self, model: &M) -> Result<(), SlaveError> {
        let y = self.state();
        let mut wrapped = y;
        model.normalize(&mut wrapped);
        if wrapped
            .iter()
            .zip(&y)
            .all(|(a, b)| a.to_bits() == b.to_bits())
        {
            Ok(())
        } else {
            Err(SlaveError::Decode(
                "an angle of the state is outside its range [0, 2 pi)".into(),
            ))
        }
    }
}

/// Bounds of the variational tangent's squared length `[-]` between which it is not
/// renormalised after an accepted step: the tangent equation is linear, so its length
/// changes neither its direction nor its growth, and factors of 10⁵⁰ either side of 1 keep
/// far from the exponent range's 10³⁰⁸. Only outside them is the tangent renormalised
/// ([`settle_tangent`]); the sum read at a communication point adds ln |v|
/// ([`Engine::lyapunov_sum_now`]). So the renormalisations fall where the substeps put
/// them, not where a run is cut into communication steps.
pub(crate) const TANGENT_SQUARES: std::ops::RangeInclusive<f64> = 1e-100..=1e100;

/// After an accepted piece of length `h`: renormalises the perturbation in `z[N..]` (the
/// reference in `z[..N]`) by `method` with separation `d0`, adding ln(L/L₀) to `sum` and `h`
/// to `time`; the variational tangent only when its squared length leaves
/// [`TANGENT_SQUARES`].
#[inline]
pub(crate) fn renormalize<const N: usize>(
    z: &mut [f64],
    h: f64,
    method: LyapunovMethod,
    d0: f64,
    sum: &mut f64,
    time: &mut f64,
) {
    let (head, tail) = z.split_at_mut(N);
    match method {
        LyapunovMethod::TwoTrajectory => {
            let l = tail
                .iter()
                .zip(head.iter())
                .map(|(p, r)| (p - r) * (p - r))
                .sum::<f64>()
                .sqrt();
            if l > 0.0 && l.is_finite() {
                *sum += (l / d0).ln();
                for (p, r) in tail.iter_mut().zip(head.iter()) {
                    *p = r + (*p - r) * (d0 / l);
                }
            }
        }
        LyapunovMethod::Variational => {
            let squares = tail.iter().map(|v| v * v).sum::<f64>();
            if !TANGENT_SQUARES.contains(&squares) {
                settle_tangent(tail, sum);
            }
        }
    }
    *time += h;
}

/// The length L = |v| of the variational tangent `v`, if it is positive and finite.
#[inline]
fn tangent_length(v: &[f64]) -> Option<f64> {
    let l = v.iter().map(|v| v * v).sum::<f64>().sqrt();
    (l > 0.0 && l.is_finite()).then_some(l)
}

/// Renormalises the variational tangent `v` to unit length L = |v|, adding ln L to `sum`
/// (nothing if L is 0 or not finite: the step's finiteness check reports that).
#[inline]
pub(crate) fn settle_tangent(v: &mut [f64], sum: &mut f64) {
    if let Some(l) = tangent_length(v) {
        *sum += l.ln();
        v.iter_mut().for_each(|v| *v /= l);
    }
}

/// Most substeps one communication step may take (about a minute of work), so that no call
/// can run for hours by mistake.
pub const MAX_SUBSTEPS_PER_CALL: f64 = 2.5e8;

/// The integration and analysis settings every slave shares: the FMI parameters
/// `steps_per_period`, `adaptive`, `tolerance`, `locate_contacts`, `lyapunov`,
/// `lyapunov_d0` and `record_poincare`, and the integrals switch (CombiningGear's
/// `energy_balance`; SpurGearPair has none and keeps it off).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Numerics {
    /// Gill substeps per mesh period (fixed stepping) `[-]`.
    pub steps_per_period: i32,
    /// Step doubling instead of fixed substeps.
    pub adaptive: bool,
    /// Local error tolerance of step doubling `[-]`.
    pub tolerance: f64,
    /// Locate switching-surface crossings inside a substep.
    pub locate: bool,
    /// 0 off, 1 two-trajectory, 2 variational.
    pub lyapunov: i32,
    /// Separation L₀ of the two-trajectory method `[-]`.
    pub d0: f64,
    /// Record Poincaré samples.
    pub record: bool,
    /// Carry the model's running integrals (not together with a Lyapunov method).
    pub integrals: bool,
    /// Integrate the fundamental matrix of each step (the monodromy matrix).
    pub monodromy: bool,
    /// Value reference of the parameter of the parameter derivative (0: none).
    pub monodromy_parameter: i32,
}

/// The `lyapunov` code of the spectrum.
pub const SPECTRUM: i32 = 3;

impl Default for Numerics {
    fn default() -> Self {
        Self {
            steps_per_period: 128,
            adaptive: false,
            tolerance: 1e-8,
            locate: true,
            lyapunov: 0,
            d0: 1e-4,
            record: false,
            integrals: false,
            monodromy: false,
            monodromy_parameter: 0,
        }
    }
}

impl Numerics {
    /// The Lyapunov method of λ₁, if on.
    pub fn method(&self) -> Option<LyapunovMethod> {
        LyapunovMethod::from_code(self.lyapunov)
    }

    /// Whether the Lyapunov spectrum is on (`lyapunov = 3`).
    pub fn spectrum(&self) -> bool {
        self.lyapunov == SPECTRUM
    }

    /// Whether the engine carries the variational companion (monodromy or spectrum).
    pub fn variational(&self) -> bool {
        self.monodromy || self.spectrum()
    }

    /// The companion the engine carries: the Lyapunov perturbation if a method is on, else
    /// the integrals if asked for (the two share the companion slots; see
    /// [`Numerics::check_companion`]).
    pub fn companion(&self) -> Option<Companion> {
        match (self.method(), self.integrals) {
            (Some(m), _) => Some(Companion::Lyapunov(m)),
            (None, true) => Some(Companion::Integrals),
            (None, false) => None,
        }
    }

    /// Refuses a Lyapunov method together with the integrals: `integrals_name` is the FMI
    /// name of the switch that asks for them.
    pub fn check_companion(&self, integrals_name: &str) -> Result<(), String> {
        if self.monodromy && self.lyapunov != 0 {
            return Err(format!(
                "monodromy = true and lyapunov = {} cannot be combined (the monodromy matrix restarts at the identity every step, the Lyapunov estimates go on): set one of them off",
                self.lyapunov
            ));
        }
        if self.monodromy && self.integrals {
            return Err(format!(
                "monodromy = true and {integrals_name} = true cannot be combined: set one of them off"
            ));
        }
        if self.integrals && (self.method().is_some() || self.spectrum()) {
            return Err(format!(
                "{integrals_name} = true and lyapunov = {} cannot be combined (both use the state's companion slots): set one of them off",
                self.lyapunov
            ));
        }
        Ok(())
    }

    /// Solver settings at dimensionless mesh frequency `mesh_rate` (time unit: the inverse
    /// of the model's natural frequency): `steps_per_period` equal substeps per mesh period
    /// (model.md §10), except below `mesh_rate` = 1/2, where a whole number of substeps per
    /// mesh period keeps at least `steps_per_period`/2 substeps per natural period 2π, so
    /// the stiffest modes stay resolved however slow the mesh.
    pub fn settings(&self, mesh_rate: f64) -> SolverSettings {
        let per_period = (f64::from(self.steps_per_period) / (2.0 * mesh_rate).min(1.0)).ceil();
        SolverSettings {
            h_max: TAU / (mesh_rate * per_period),
            adaptive: self.adaptive,
            tolerance: self.tolerance,
            h_max_adaptive: TAU / (4.0 * mesh_rate.max(1.0)),
            locate: self.locate,
            // The work of the most fixed substeps a call may take (4 evaluations each).
            max_evaluations: (4.0 * MAX_SUBSTEPS_PER_CALL) as u64,
        }
    }

    /// Refuses a communication step of `h` seconds (`span` dimensionless) that needs more
    /// substeps than [`MAX_SUBSTEPS_PER_CALL`].
    pub fn check_step(&self, h: f64, span: f64, mesh_rate: f64) -> Result<(), String> {
        let s = self.settings(mesh_rate);
        let substeps = span
            / if s.adaptive {
                s.h_max_adaptive
            } else {
                s.h_max
            };
        if substeps.is_finite() && substeps <= MAX_SUBSTEPS_PER_CALL {
            return Ok(());
        }
        Err(format!(
            "communicationStepSize = {h} s needs at least {substeps:.3e} substeps, more than the {MAX_SUBSTEPS_PER_CALL:e} one fmi2DoStep may take (about {:.3e} mesh periods); use shorter communication steps",
            MAX_SUBSTEPS_PER_CALL / f64::from(self.steps_per_period)
        ))
    }

    /// Appends the settings.
    pub fn encode(&self, w: &mut Writer<'_>) {
        w.i32(self.steps_per_period);
        w.bool(self.adaptive);
        w.f64(self.tolerance);
        w.bool(self.locate);
        w.i32(self.lyapunov);
        w.f64(self.d0);
        w.bool(self.record);
        w.bool(self.integrals);
        w.bool(self.monodromy);
        w.i32(self.monodromy_parameter);
    }

    /// Reads what [`Numerics::encode`] wrote.
    pub fn decode(r: &mut Reader<'_>) -> Result<Self, SlaveError> {
        Ok(Self {
            steps_per_period: r.i32()?,
            adaptive: r.bool()?,
            tolerance: r.f64()?,
            locate: r.bool()?,
            lyapunov: r.i32()?,
            d0: r.f64()?,
            record: r.bool()?,
            integrals: r.bool()?,
            monodromy: r.bool()?,
            monodromy_parameter: r.i32()?,
        })
    }
}

impl<const N: usize, const NA: usize> Engine<N, NA> {
    /// One communication step of `span` (dimensionless) with `numerics` at mesh frequency
    /// `mesh_rate`; on any failure (solver error, non-finite state, a state beyond `limit`,
    /// or a final reference state that `accept` refuses, e.g. because an output computed
    /// from it overflows) the engine is left exactly as before.
    #[allow(clippy::too_many_arguments)]
    pub fn step<M: Dynamics<N, NA>>(
        &mut self,
        model: &M,
        span: f64,
        numerics: &Numerics,
        mesh_rate: f64,
        limit: f64,
        sensitivity: Option<&Sensitivity<M>>,
        accept: impl FnOnce(&[f64; N]) -> Result<(), String>,
    ) -> Result<(), SlaveError> {
        let saved = self.clone();
        let settings = numerics.settings(mesh_rate);
        let result = self
            .advance_with(model, span, &settings, numerics, sensitivity)
            .map_err(SlaveError::from)
            .and_then(|()| self.check_finite(limit))
            .and_then(|()| {
                accept(&self.state()).map_err(|what| SlaveError::Diverged {
                    detail: format!("{what} is not a finite number"),
                })
            });
        if result.is_err() {
            *self = saved;
        }
        result
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn substeps_per_mesh_period_follow_the_specification_down_to_half_the_natural_frequency() {
        let n = Numerics::default();
        let per_period = |w: f64| (TAU / w / n.settings(w).h_max).round();
        for w in [3.0, 1.0, 0.788, 0.5] {
            assert_eq!(per_period(w), 128.0, "ω = {w}");
        }
        // Below ω = 1/2: ⌈128/(2ω)⌉, at least 64 substeps per natural period 2π.
        assert_eq!(per_period(0.25), 256.0);
        assert_eq!(per_period(0.3), (128.0_f64 / 0.6).ceil());
        assert!(n.settings(0.01).h_max <= TAU / 64.0 + 1e-15);
        // The varying-step variant may do the work of the most fixed substeps a call takes.
        assert_eq!(
            n.settings(1.0).max_evaluations as f64,
            4.0 * MAX_SUBSTEPS_PER_CALL
        );
    }
}
