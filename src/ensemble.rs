//! Ensembles: many independent trajectories of the reduced model (members, each with its
//! own parameters and torques, Poincaré recorder, λ₁ companion, contact location and
//! failure) integrated in lockstep, their states in the lanes of vector registers
//! (structure of arrays, [`Lanes`]).
//!
//! Member `k` gives the bits a single [`Engine`] gives with the same model, numerics and
//! communication steps (as [`crate::gear::GearSlave::do_step`] drives it): every lane runs
//! the substep of [`crate::model::kernel`] that the single engine runs, and everything
//! that is not the substep — substep counts, sample instants, contact location, λ₁
//! renormalisation, divergence checks — is the single engine's own code or the same
//! operations on the member's lane. A member whose substep crosses a backlash boundary is
//! located on its own (the scalar stepper) and rejoins the lockstep at the next substep; a
//! member whose step fails is left as it was before that step, its failure recorded, and
//! is not stepped again; the others go on.
#![forbid(unsafe_code)]

use crate::engine::{
    renormalize, settle_tangent, Engine, LyapunovMethod, Numerics, SAMPLE_SNAP, TANGENT_SQUARES,
};
use crate::gear::{snapshot_finite, DIVERGENCE_LIMIT};
use crate::model::kernel::{Coeffs, Kind, Rotation, Stages};
use crate::model::{state, wrap_tau, Excitation, PairSystem, ReducedGear, TangentSystem, NA, NY};
use crate::simd::Unit;
use crate::slave::SlaveError;
use crate::solver::{
    all_finite, each_index, Integrator, Lane, Lanes, Mode, OdeSystem, SolverError, SolverSettings,
    MAX_SUBSTEPS,
};
use std::f64::consts::TAU;

/// One member: its model, its engine (state, λ₁ sums, recorder, counters) and the failure
/// that stopped it, if any.
#[derive(Debug, Clone)]
pub struct Member {
    /// The model with the member's parameters and torques.
    pub model: ReducedGear,
    /// The member's trajectory, companion and recorder.
    pub engine: Engine<NY, NA>,
    /// Why the member stopped (its engine is as before the failed step); None while it runs.
    pub failure: Option<SlaveError>,
}

/// Independent members integrated in lockstep.
#[derive(Debug, Clone)]
pub struct Ensemble {
    members: Vec<Member>,
    numerics: Numerics,
    unit: Unit,
}

/// Why an ensemble cannot be built.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum EnsembleError {
    /// Members and start states differ in number, or there are none.
    #[error("{members} members but {states} start states (at least one of each, as many states as members)")]
    Count { members: usize, states: usize },
    /// Members must share the kind of excitation (time or angle).
    #[error("members mix time and angle excitation")]
    MixedExcitation,
    /// Only fixed substeps are integrated in lockstep.
    #[error("adaptive stepping is not available for ensembles")]
    Adaptive,
    /// The running integrals are not carried by ensembles.
    #[error("the energy-balance integrals are not available for ensembles")]
    Integrals,
}

impl Ensemble {
    /// Members with models `models`, starting at `y0` (one state each), with `numerics`
    /// (fixed substeps; λ₁ off, two-trajectory or variational; any recorder and location
    /// setting), on [`Unit::for_ensembles`].
    pub fn new(
        models: &[ReducedGear],
        y0: &[[f64; NY]],
        numerics: Numerics,
    ) -> Result<Self, EnsembleError> {
        if models.is_empty() || models.len() != y0.len() {
            return Err(EnsembleError::Count {
                members: models.len(),
                states: y0.len(),
            });
        }
        let excitation = models[0].params.excitation;
        if models.iter().any(|m| m.params.excitation != excitation) {
            return Err(EnsembleError::MixedExcitation);
        }
        if numerics.adaptive {
            return Err(EnsembleError::Adaptive);
        }
        if numerics.integrals {
            return Err(EnsembleError::Integrals);
        }
        let members = models
            .iter()
            .zip(y0)
            .map(|(m, y)| Member {
                model: *m,
                engine: Engine::new(y, numerics.method(), numerics.d0),
                failure: None,
            })
            .collect();
        Ok(Self {
            members,
            numerics,
            unit: Unit::for_ensembles(),
        })
    }

    /// The same ensemble on vector unit `unit` (the baseline code if the CPU lacks it):
    /// lanes of 8 on AVX-512, 4 on AVX2, 1 on the baseline. Every unit gives the same bits.
    pub fn with_unit(mut self, unit: Unit) -> Self {
        self.unit = if unit.available() { unit } else { Unit::Scalar };
        self
    }

    /// The unit the ensemble runs on.
    pub fn unit(&self) -> Unit {
        self.unit
    }

    /// The members.
    pub fn members(&self) -> &[Member] {
        &self.members
    }

    /// Member `k`.
    pub fn member(&self, k: usize) -> &Member {
        &self.members[k]
    }

    /// Puts back member `k` as it was saved: its engine and its failure (the model stays).
    pub fn restore_member(
        &mut self,
        k: usize,
        engine: Engine<NY, NA>,
        failure: Option<SlaveError>,
    ) {
        self.members[k].engine = engine;
        self.members[k].failure = failure;
    }

    /// Replaces the model of member `k` (a tunable set during the run).
    pub fn set_model(&mut self, k: usize, model: ReducedGear) {
        self.members[k].model = model;
    }

    /// The numerics shared by all members.
    pub fn numerics(&self) -> &Numerics {
        &self.numerics
    }

    /// Switches λ₁ to `code` (0 off, 1 two-trajectory, 2 variational) for every running
    /// member, as [`Engine::set_lyapunov`] does for one during a run.
    pub fn set_lyapunov(&mut self, code: i32) {
        let mut numerics = self.numerics;
        for m in &mut self.members {
            let mut n = self.numerics;
            m.engine.set_lyapunov(&mut n, code, true);
            numerics = n;
        }
        self.numerics = numerics;
    }

    /// One communication step of `h` seconds for every running member (each member's
    /// span is `h` times its natural frequency, as in [`crate::gear::GearSlave`]).
    pub fn step(&mut self, h: f64) {
        let unit = self.unit;
        match unit {
            Unit::Avx512 => self.step_lanes_short_tail::<8, 4>(unit, h),
            Unit::Avx2 => self.step_lanes::<4>(unit, h),
            Unit::Scalar => self.step_lanes::<1>(unit, h),
        }
    }

    /// [`Ensemble::step`] with `W` lanes on `unit`: the running members in groups of `W`,
    /// each group's step compiled for `unit` ([`crate::simd::on_unit`]).
    pub fn step_lanes<const W: usize>(&mut self, unit: Unit, h: f64) {
        let numerics = self.numerics;
        let mut running = self.running();
        for group in running.chunks_mut(W) {
            step_group::<W>(unit, &numerics, group, h);
        }
    }

    /// [`Ensemble::step_lanes`] with `W` lanes, except that a last group of at most `V`
    /// members runs in `V` lanes (20 members on AVX-512: 8 + 8 + 4 instead of three
    /// groups of 8 with 4 lanes idle). Every grouping gives the same bits.
    pub fn step_lanes_short_tail<const W: usize, const V: usize>(&mut self, unit: Unit, h: f64) {
        let numerics = self.numerics;
        let mut running = self.running();
        let tail = running.len() % W;
        let split = if tail > 0 && tail <= V {
            running.len() - tail
        } else {
            running.len()
        };
        let (full, short) = running.split_at_mut(split);
        for group in full.chunks_mut(W) {
            step_group::<W>(unit, &numerics, group, h);
        }
        if !short.is_empty() {
            step_group::<V>(unit, &numerics, short, h);
        }
    }

    /// The members still running.
    fn running(&mut self) -> Vec<&mut Member> {
        self.members
            .iter_mut()
            .filter(|m| m.failure.is_none())
            .collect()
    }
}

/// One step of `h` for `group` (at most `W` members) in `W` lanes on `unit`.
fn step_group<const W: usize>(unit: Unit, numerics: &Numerics, group: &mut [&mut Member], h: f64) {
    let models: Vec<ReducedGear> = group.iter().map(|m| m.model).collect();
    match numerics.method() {
        None => run_group_on::<W, NY, _, _>(unit, group, h, numerics, &models, |_| Kind::Plain),
        Some(LyapunovMethod::TwoTrajectory) => {
            let systems: Vec<_> = models.iter().map(PairSystem).collect();
            run_group_on::<W, NA, _, _>(unit, group, h, numerics, &systems, |_| Kind::Pair)
        }
        Some(LyapunovMethod::Variational) => {
            let systems: Vec<_> = models.iter().map(TangentSystem).collect();
            run_group_on::<W, NA, _, _>(unit, group, h, numerics, &systems, Kind::Tangent)
        }
    }
}

/// [`GroupStep`] of `systems` (one per member, `M` states each) compiled for `unit`.
fn run_group_on<const W: usize, const M: usize, S, K>(
    unit: Unit,
    members: &mut [&mut Member],
    h: f64,
    numerics: &Numerics,
    systems: &[S],
    kind: K,
) where
    S: OdeSystem<M>,
    K: Fn(Option<[Lanes<W>; 2]>) -> Kind<Lanes<W>>,
{
    crate::simd::on_unit(
        unit,
        GroupStep::<W, M, S, K> {
            unit,
            members,
            h,
            numerics,
            systems,
            kind,
            method: numerics.method(),
        },
    );
}

/// What follows the piece being integrated, in [`Engine::advance`]'s loop.
#[derive(Debug, Clone, Copy)]
enum After {
    /// Nothing (no recorder).
    Nothing,
    /// A sample, the piece being this long.
    Sample(f64),
    /// The sampling clock advances by the rest of the span.
    Clock,
}

/// A member's progress through one communication step.
struct Progress {
    /// Still stepping.
    active: bool,
    /// The engine before the step (restored on failure).
    saved: Engine<NY, NA>,
    /// Span of the step not yet cut into pieces.
    remaining: f64,
    /// The single piece of a step without recorder has been started.
    started: bool,
    after: After,
    /// Substeps of the current piece, and those taken.
    n: u64,
    k: u64,
    h: f64,
    mode: Mode,
    settings: SolverSettings,
}

impl Progress {
    fn new(m: &Member, h: f64, numerics: &Numerics) -> Self {
        let p = &m.model.params;
        let mesh_rate = match p.excitation {
            Excitation::Time => p.omega,
            Excitation::Angle => p
                .omega
                .max(f64::from(p.z3) * m.engine.z[state::THETA3_RATE].abs()),
        };
        Self {
            active: true,
            saved: m.engine.clone(),
            remaining: h * m.model.derived.omega_n,
            started: false,
            after: After::Nothing,
            n: 0,
            k: 0,
            h: 0.0,
            mode: Mode::default(),
            settings: numerics.settings(mesh_rate),
        }
    }
}

/// Finishes the piece just integrated and starts the next one with substeps, following
/// [`Engine::advance`] and [`Integrator::advance`]; false when the step is done.
fn next_piece<const M: usize, S: OdeSystem<M>>(
    m: &mut Member,
    g: &mut Progress,
    sys: &S,
    z: &[f64; M],
    record: bool,
) -> Result<bool, SolverError> {
    let rate = m.model.params.omega;
    loop {
        match std::mem::replace(&mut g.after, After::Nothing) {
            After::Nothing => {}
            After::Sample(piece) => {
                g.remaining -= piece;
                m.engine.sample_phase = 0.0;
                m.engine.z[..M].copy_from_slice(z);
                m.engine.take_sample(&m.model);
            }
            After::Clock => {
                m.engine.sample_phase += g.remaining * rate;
                g.remaining = 0.0;
            }
        }
        let piece = if record {
            if g.remaining.is_nan() || g.remaining <= 0.0 {
                return Ok(false);
            }
            let remaining = g.remaining;
            let to_sample = (TAU - m.engine.sample_phase) / rate;
            if to_sample <= remaining * (1.0 + SAMPLE_SNAP) {
                let piece = if remaining - to_sample < SAMPLE_SNAP * TAU / rate {
                    remaining
                } else {
                    to_sample
                };
                g.after = After::Sample(piece);
                piece
            } else {
                g.after = After::Clock;
                remaining
            }
        } else {
            if g.started {
                return Ok(false);
            }
            g.started = true;
            g.remaining
        };
        if piece <= 0.0 {
            continue;
        }
        // Integrator::advance, fixed substeps.
        if !piece.is_finite() {
            return Err(SolverError::BadSpan { span: piece });
        }
        let count = ((piece / g.settings.h_max) * (1.0 - 1e-12)).ceil().max(1.0);
        if count.is_nan() || count > MAX_SUBSTEPS {
            return Err(SolverError::BadSpan { span: piece });
        }
        g.n = count as u64;
        g.k = 0;
        g.h = piece / g.n as f64;
        g.mode = if g.settings.locate && sys.switch_count() > 0 {
            Mode::at_start(sys, z, g.h)
        } else {
            Mode::default()
        };
        return Ok(true);
    }
}

/// The member's scalar observer after an accepted piece (as [`Engine`]'s).
fn observe<const M: usize>(
    y: &mut [f64; M],
    h: f64,
    method: Option<LyapunovMethod>,
    d0: f64,
    sum: &mut f64,
    time: &mut f64,
) {
    ReducedGear::wrap_phase(y);
    if let Some(method) = method {
        renormalize::<NY>(y, h, method, d0, sum, time);
    }
}

fn lane_of<const W: usize, const M: usize>(z: &[Lanes<W>; M], k: usize) -> [f64; M] {
    std::array::from_fn(|i| z[i].0[k])
}

fn set_lane<const W: usize, const M: usize>(z: &mut [Lanes<W>; M], k: usize, y: &[f64; M]) {
    for (zi, yi) in z.iter_mut().zip(y) {
        zi.0[k] = *yi;
    }
}

/// One communication step of a group of up to `W` members, as a [`crate::simd::Job`]
/// (compiled for the unit it runs on).
struct GroupStep<'a, 'b, const W: usize, const M: usize, S, K> {
    unit: Unit,
    members: &'a mut [&'b mut Member],
    h: f64,
    numerics: &'a Numerics,
    systems: &'a [S],
    kind: K,
    method: Option<LyapunovMethod>,
}

impl<const W: usize, const M: usize, S, K> crate::simd::Job for GroupStep<'_, '_, W, M, S, K>
where
    S: OdeSystem<M>,
    K: Fn(Option<[Lanes<W>; 2]>) -> Kind<Lanes<W>>,
{
    #[inline(always)]
    fn run(self) {
        run_group::<W, M, S, K>(
            self.unit,
            self.members,
            self.h,
            self.numerics,
            self.systems,
            self.kind,
            self.method,
        );
    }
}

/// Integrates one communication step of `h` seconds for up to `W` members in lockstep.
///
/// Between the members' piece boundaries the lanes take a batch of substeps in which the
/// per-member work is lane operations: the crossing test, the phase wrap, the λ₁
/// renormalisation and the sums (in lanes until the member's step ends), the work counters
/// (added per batch: the wrapping sums are the same). A member whose substep crosses a
/// backlash boundary is located by the scalar stepper and put back in its lane. Finiteness,
/// which the single stepper tests after every located substep (and every 64th without
/// location), is tested where the result shows: a non-finite state stays non-finite under
/// every substep (each state is its old value plus an increment, and neither the phase wrap
/// nor the renormalisation makes a non-finite value finite), so with location the test at the
/// end of the piece fails the member with the error of the substep that went non-finite
/// (`NonFinite` at the substep size), before anything of the piece is kept; without
/// location the batches end at the 64th substeps, where the single stepper tests.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn run_group<const W: usize, const M: usize, S, K>(
    unit: Unit,
    members: &mut [&mut Member],
    h: f64,
    numerics: &Numerics,
    systems: &[S],
    kind: K,
    method: Option<LyapunovMethod>,
) where
    S: OdeSystem<M>,
    K: Fn(Option<[Lanes<W>; 2]>) -> Kind<Lanes<W>>,
{
    let n = members.len();
    let mut coeffs = Coeffs::<Lanes<W>>::splat(members[0].model.coeffs());
    coeffs.same_phase = members.iter().all(|m| m.model.coeffs().same_phase);
    for (k, m) in members.iter().enumerate() {
        coeffs.set_lane(k, m.model.coeffs());
    }
    let mut progress: Vec<Progress> = members
        .iter()
        .map(|m| Progress::new(m, h, numerics))
        .collect();
    let zero = Lanes::<W>::splat(0.0);
    let (mut za, mut zb) = ([zero; M], [zero; M]);
    let (mut sums, mut times) = (zero, zero);
    let mut b = zero;
    let mut active = [false; W];
    for (k, m) in members.iter_mut().enumerate() {
        m.engine.samples.clear();
        m.engine.samples_taken = 0;
        let y: [f64; M] = std::array::from_fn(|i| m.engine.z[i]);
        set_lane(&mut za, k, &y);
        sums.0[k] = m.engine.lyapunov_sum;
        times.0[k] = m.engine.lyapunov_time;
        b.0[k] = m.model.params.b;
        active[k] = true;
    }
    // The state before and after a substep; swapped by reference after each.
    let (mut z, mut y1) = (&mut za, &mut zb);
    let mut f0 = [zero; M];
    let mut rot = Rotation::<Lanes<W>>::none();
    let mut stages = Stages::<Lanes<W>, M>::new();
    let mut hs = zero;
    let mut slopes = [zero; 2];
    let locate = numerics.locate;
    let d0 = numerics.d0;
    let fail = |m: &mut Member, g: &mut Progress, e: SlaveError| {
        m.engine = g.saved.clone();
        m.failure = Some(e);
        g.active = false;
    };
    loop {
        // Members between pieces: finish the piece, start the next or end the step.
        for k in 0..n {
            let (m, g) = (&mut *members[k], &mut progress[k]);
            if !g.active || g.k < g.n {
                continue;
            }
            let y = lane_of(z, k);
            if locate && g.n > 0 && !all_finite(&y) {
                let at = g.h;
                fail(m, g, SolverError::NonFinite { at }.into());
                active[k] = false;
                continue;
            }
            match next_piece(m, g, &systems[k], &y, numerics.record) {
                Ok(true) => {
                    hs.0[k] = g.h;
                    set_slopes(&mut slopes, k, &g.mode);
                }
                Ok(false) => {
                    g.active = false;
                    active[k] = false;
                    m.engine.z[..M].copy_from_slice(&y);
                    m.engine.lyapunov_sum = sums.0[k];
                    m.engine.lyapunov_time = times.0[k];
                    let result = m.engine.check_finite(DIVERGENCE_LIMIT).and_then(|()| {
                        snapshot_finite(&m.model, &m.engine.state()).map_err(|what| {
                            SlaveError::Diverged {
                                detail: format!("{what} is not a finite number"),
                            }
                        })
                    });
                    if let Err(e) = result {
                        fail(m, g, e);
                    }
                }
                Err(e) => {
                    fail(m, g, SlaveError::from(e));
                    active[k] = false;
                }
            }
        }
        // Substeps until the next piece boundary of a running member (without location,
        // or the next 64th substep, where the single stepper tests finiteness).
        let mut batch = u64::MAX;
        for g in progress.iter().filter(|g| g.active) {
            batch = batch.min(g.n - g.k);
            if !locate {
                batch = batch.min(64 - g.k % 64);
            }
        }
        if batch == u64::MAX {
            break;
        }
        let mut crossed = [0u64; W];
        for _ in 0..batch {
            let kind = kind(locate.then_some(slopes));
            crate::simd::substep_with(
                unit,
                &coeffs,
                kind,
                &mut rot,
                z,
                &mut f0,
                true,
                hs,
                y1,
                &mut stages,
            );
            // Which members cross a backlash boundary: they are located on their own.
            let crossing = if locate {
                crossing_lanes(&b, z, y1, &active)
            } else {
                [false; W]
            };
            std::mem::swap(&mut z, &mut y1);
            // `y1` now holds the state before the substep, `z` the state after.
            if crossing.iter().any(|&c| c) {
                for k in 0..n {
                    if !crossing[k] {
                        continue;
                    }
                    let (mut y, mut f, mut y_1) = (lane_of(y1, k), lane_of(&f0, k), lane_of(z, k));
                    let (m, g) = (&mut *members[k], &mut progress[k]);
                    crossed[k] += 1;
                    let e = &mut m.engine;
                    bump4(&mut e.integrator);
                    let (sum, time) = (&mut sums.0[k], &mut times.0[k]);
                    let r = e.integrator.finish_with_location(
                        &systems[k],
                        &mut y,
                        &mut f,
                        &mut y_1,
                        g.h,
                        &g.settings,
                        &mut g.mode,
                        &mut |y: &mut [f64; M], h| observe(y, h, method, d0, sum, time),
                    );
                    set_lane(z, k, &y);
                    set_slopes(&mut slopes, k, &g.mode);
                    if let Err(e) = r {
                        fail(m, g, e.into());
                        active[k] = false;
                    }
                }
            }
            // The others: observed (phase wrap, λ₁ renormalisation) on their lanes (the
            // located ones' phases are wrapped already).
            wrap_phase_lanes(&mut z[state::PHI]);
            if let Some(method) = method {
                let on: [bool; W] = std::array::from_fn(|k| active[k] && !crossing[k]);
                renormalize_lanes(z, &hs, &on, method, d0, &mut sums, &mut times);
            }
        }
        // The batch's substeps in the counters of the members still running, and the
        // single stepper's test at every 64th substep without location.
        for k in 0..n {
            let (m, g) = (&mut *members[k], &mut progress[k]);
            if !g.active {
                continue;
            }
            g.k += batch;
            let st = &mut m.engine.integrator.stats;
            st.rhs_evaluations = st.rhs_evaluations.wrapping_add(4 * (batch - crossed[k]));
            st.accepted_steps = st.accepted_steps.wrapping_add(batch - crossed[k]);
            if !locate && g.k % 64 == 0 && !all_finite(&lane_of(z, k)) {
                let at = g.k as f64 * g.h;
                fail(m, g, SolverError::NonFinite { at }.into());
                active[k] = false;
            }
        }
    }
}

/// [`crate::model::kernel::crosses`] of each lane `active` from `z` to `z1`.
#[inline(always)]
fn crossing_lanes<const W: usize, const M: usize>(
    b: &Lanes<W>,
    z: &[Lanes<W>; M],
    z1: &[Lanes<W>; M],
    active: &[bool; W],
) -> [bool; W] {
    let mut any = [false; W];
    for i in [state::D13, state::D23] {
        let (d, d1) = (z[i], z1[i]);
        let (above, above1) = (d - *b, d1 - *b);
        let (below, below1) = (d + *b, d1 + *b);
        let (s, t) = (above * above1, below * below1);
        for (a, (s, t)) in any.iter_mut().zip(s.0.iter().zip(t.0.iter())) {
            *a |= (*s < 0.0) | (*t < 0.0);
        }
    }
    std::array::from_fn(|k| any[k] & active[k])
}

/// [`ReducedGear::wrap_phase`] of every lane.
#[inline(always)]
#[allow(clippy::manual_range_contains)]
fn wrap_phase_lanes<const W: usize>(phi: &mut Lanes<W>) {
    let outside = phi
        .0
        .iter()
        // `&` and `|`, not `contains` (`&&`): no branch per lane, so the fold vectorises.
        .fold(false, |o, &x| o | !((x >= 0.0) & (x < TAU)));
    if outside {
        for x in phi.0.iter_mut() {
            if !(0.0..TAU).contains(x) {
                *x = wrap_tau(*x);
            }
        }
    }
}

/// [`renormalize`] on the lanes `on` of `z` (each lane's piece `h`, its sums in `sums`
/// and `times`), with the same operations in the same order lane by lane; the logarithms
/// one lane at a time.
#[inline(always)]
fn renormalize_lanes<const W: usize, const M: usize>(
    z: &mut [Lanes<W>; M],
    h: &Lanes<W>,
    on: &[bool; W],
    method: LyapunovMethod,
    d0: f64,
    sums: &mut Lanes<W>,
    times: &mut Lanes<W>,
) {
    let p = M - NY;
    let difference = |i: usize, z: &[Lanes<W>; M]| match method {
        LyapunovMethod::TwoTrajectory => z[NY + i] - z[i],
        LyapunovMethod::Variational => z[NY + i],
    };
    // The scalar sum starts at −0.0, which adds nothing to the first square.
    let wide = W > 4;
    let d = difference(0, z);
    let mut squares = d * d;
    each_index!(wide, 1..p, |i| {
        let d = difference(i, z);
        squares = squares + d * d;
    });
    // Every lane observed adds its piece to its time, whatever the method.
    for ((t, &dt), &on) in times.0.iter_mut().zip(&h.0).zip(on) {
        if on {
            *t += dt;
        }
    }
    if method == LyapunovMethod::Variational {
        // A lane's tangent is renormalised only outside the bounds, as the scalar code does it.
        for (k, &s) in squares.0.iter().enumerate() {
            if !on[k] || TANGENT_SQUARES.contains(&s) {
                continue;
            }
            let mut v = [0.0; NY];
            for (i, x) in v[..p].iter_mut().enumerate() {
                *x = z[NY + i].0[k];
            }
            settle_tangent(&mut v[..p], &mut sums.0[k]);
            for (i, x) in v[..p].iter().enumerate() {
                z[NY + i].0[k] = *x;
            }
        }
        return;
    }
    // The two-trajectory method: every substep, back to d0 along the separation.
    let mut l = squares;
    for x in l.0.iter_mut() {
        *x = x.sqrt();
    }
    let apply: [bool; W] = std::array::from_fn(|k| on[k] & (l.0[k] > 0.0) & l.0[k].is_finite());
    for ((sum, &a), &l) in sums.0.iter_mut().zip(&apply).zip(&l.0) {
        if a {
            *sum += (l / d0).ln();
        }
    }
    if !apply.iter().any(|&a| a) {
        return;
    }
    // Lane by lane the scalar code's operations; the lanes not applied keep their values.
    let scale: Lanes<W> = Lanes(std::array::from_fn(|k| d0 / l.0[k]));
    let mut keep = [0u64; W];
    for (kept, &a) in keep.iter_mut().zip(&apply) {
        *kept = if a { 0 } else { u64::MAX };
    }
    // Plain lane loops (not `array::from_fn`), which map onto the unit's registers.
    each_index!(wide, 0..p, |i| {
        let (r, v) = (z[i], z[NY + i]);
        let new = r + (v - r) * scale;
        let mut kept = new;
        for (((o, n), v), m) in kept.0.iter_mut().zip(new.0).zip(v.0).zip(keep) {
            *o = f64::from_bits((n.to_bits() & !m) | (v.to_bits() & m));
        }
        z[NY + i] = kept;
    });
}

/// The tangent's dead-zone slopes of lane `k` from its contact sides (with location).
fn set_slopes<const W: usize>(slopes: &mut [Lanes<W>; 2], k: usize, mode: &Mode) {
    if mode.as_slice().len() >= 4 {
        let s = ReducedGear::slopes_in_mode(mode.as_slice());
        slopes[0].0[k] = s[0];
        slopes[1].0[k] = s[1];
    }
}

fn bump4(i: &mut Integrator) {
    i.stats.rhs_evaluations = i.stats.rhs_evaluations.wrapping_add(4);
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::{GearParameters, Loads};

    /// A single engine driven as [`crate::gear::GearSlave::do_step`] drives it.
    struct Single {
        model: ReducedGear,
        engine: Engine<NY, NA>,
        failure: Option<SlaveError>,
    }

    impl Single {
        fn step(&mut self, h: f64, numerics: &Numerics) {
            if self.failure.is_some() {
                return;
            }
            let p = &self.model.params;
            let rate = match p.excitation {
                Excitation::Time => p.omega,
                Excitation::Angle => p
                    .omega
                    .max(f64::from(p.z3) * self.engine.z[state::THETA3_RATE].abs()),
            };
            let model = &self.model;
            let span = h * model.derived.omega_n;
            if let Err(e) =
                self.engine
                    .step(model, span, numerics, rate, DIVERGENCE_LIMIT, None, |y| {
                        snapshot_finite(model, y)
                    })
            {
                self.failure = Some(e);
            }
        }
    }

    fn gear(f: impl FnOnce(&mut GearParameters, &mut Loads)) -> ReducedGear {
        let mut p = GearParameters::default();
        let mut l = Loads::default();
        f(&mut p, &mut l);
        ReducedGear::new(p, l)
    }

    /// Periodic, chaotic, contact-losing, diverging members, others differing in phase
    /// offset, torques and backlash: nine, so every width has a partly filled group.
    fn mixed(excitation: Excitation) -> Vec<ReducedGear> {
        let x = |p: &mut GearParameters| p.excitation = excitation;
        vec![
            gear(|p, _| x(p)),
            gear(|p, _| {
                x(p);
                p.omega = 0.76;
                p.en = 1.2;
            }),
            gear(|p, _| {
                x(p);
                p.en = 0.6;
                p.omega = 0.8;
            }),
            gear(|p, _| {
                x(p);
                p.en = 1e306;
                p.xi = -0.3;
            }),
            gear(|p, _| {
                x(p);
                p.psi[1] = 1.0;
                p.en = 0.3;
            }),
            gear(|p, l| {
                x(p);
                l.t1 *= 1.7;
                l.t2 *= 0.6;
                l.tl *= 1.1;
            }),
            gear(|p, _| {
                x(p);
                p.b *= 3.0;
                p.omega = 0.9;
            }),
            gear(|p, _| {
                x(p);
                p.xi = 0.02;
                p.en = 0.9;
            }),
            gear(|p, _| {
                x(p);
                p.mk = 0.4;
                p.omega = 1.3;
            }),
        ]
    }

    fn bits(v: &[f64]) -> Vec<u64> {
        v.iter().map(|x| x.to_bits()).collect()
    }

    fn same(single: &Single, m: &Member, what: &str) {
        let (a, b) = (&single.engine, &m.engine);
        assert_eq!(bits(&a.z), bits(&b.z), "{what}: state");
        assert_eq!(
            bits(&[a.lyapunov_sum, a.lyapunov_time, a.sample_phase]),
            bits(&[b.lyapunov_sum, b.lyapunov_time, b.sample_phase]),
            "{what}: sums"
        );
        assert_eq!(a.samples.len(), b.samples.len(), "{what}: samples");
        for (s, t) in a.samples.iter().zip(&b.samples) {
            assert_eq!(bits(s), bits(t), "{what}: sample");
        }
        assert_eq!(a.samples_taken, b.samples_taken, "{what}");
        assert_eq!(a.integrator, b.integrator, "{what}: stepper");
        assert_eq!(single.failure, m.failure, "{what}: failure");
    }

    fn units() -> Vec<Unit> {
        [Unit::Scalar, Unit::Avx2, Unit::Avx512]
            .into_iter()
            .filter(|u| u.available())
            .collect()
    }

    /// Runs `steps` communication steps of one mesh period for the mixed members in an
    /// ensemble on every unit and as single engines, λ₁ switched to `later` halfway, and
    /// compares.
    fn compare(models: &[ReducedGear], numerics: Numerics, later: i32, steps: usize) {
        compare_steps(models, numerics, later, steps, 1.0);
    }

    /// [`compare`] with communication steps of `periods` mesh periods; returns the single
    /// engines' λ₁ sums after the first step.
    fn compare_steps(
        models: &[ReducedGear],
        numerics: Numerics,
        later: i32,
        steps: usize,
        periods: f64,
    ) -> Vec<f64> {
        let h = periods * TAU / (models[0].params.omega * models[0].derived.omega_n);
        let mut first = Vec::new();
        let y0: Vec<[f64; NY]> = models
            .iter()
            .map(|m| m.rest_state([0.0; 2], [0.0; 2]))
            .collect();
        for unit in units() {
            let mut ens = Ensemble::new(models, &y0, numerics)
                .expect("an ensemble")
                .with_unit(unit);
            let mut num = numerics;
            let mut singles: Vec<Single> = models
                .iter()
                .zip(&y0)
                .map(|(m, y)| Single {
                    model: *m,
                    engine: Engine::new(y, num.method(), num.d0),
                    failure: None,
                })
                .collect();
            for step in 0..steps {
                if step == steps / 2 {
                    ens.set_lyapunov(later);
                    for s in &mut singles {
                        let mut n = num;
                        s.engine.set_lyapunov(&mut n, later, true);
                    }
                    num.lyapunov = later;
                }
                ens.step(h);
                for s in &mut singles {
                    s.step(h, &num);
                }
                if step == 0 && first.is_empty() {
                    first = singles.iter().map(|s| s.engine.lyapunov_sum).collect();
                }
                for (k, s) in singles.iter().enumerate() {
                    same(
                        s,
                        ens.member(k),
                        &format!("{unit:?}, member {k}, step {step}, {numerics:?}"),
                    );
                }
            }
            // The mix holds what it should: a failed member, and others that went on.
            let failed = ens.members().iter().filter(|m| m.failure.is_some()).count();
            assert_eq!(failed, 1, "{unit:?}: {failed} failed");
            assert!(ens.member(0).engine.integrator.stats.located_crossings > 0 || !num.locate);
        }
        first
    }

    fn numerics(locate: bool, lyapunov: i32) -> Numerics {
        Numerics {
            locate,
            lyapunov,
            record: true,
            ..Numerics::default()
        }
    }

    #[test]
    fn members_give_the_bits_of_single_engines_without_lyapunov() {
        for locate in [true, false] {
            compare(&mixed(Excitation::Time), numerics(locate, 0), 0, 24);
        }
    }

    #[test]
    fn members_give_the_bits_of_single_engines_in_every_grouping() {
        // Thirteen members: on AVX-512 a group of 8 and one of 5 in 8 lanes, then, once the
        // diverging member has failed, 8 and 4 in 4 lanes (`step_lanes_short_tail`).
        let mut models = mixed(Excitation::Time);
        models.extend(mixed(Excitation::Time)[4..8].iter().copied());
        assert_eq!(models.len(), 13);
        compare(&models, numerics(true, 0), 2, 12);
    }

    #[test]
    fn members_give_the_bits_of_single_engines_with_two_trajectory_lyapunov() {
        for locate in [true, false] {
            compare(&mixed(Excitation::Time), numerics(locate, 1), 1, 16);
            compare(&mixed(Excitation::Time), numerics(locate, 0), 1, 16);
        }
    }

    #[test]
    fn members_give_the_bits_of_single_engines_with_variational_lyapunov() {
        for locate in [true, false] {
            compare(&mixed(Excitation::Time), numerics(locate, 2), 2, 16);
            compare(&mixed(Excitation::Time), numerics(locate, 0), 2, 16);
        }
    }

    #[test]
    fn members_give_the_bits_of_single_engines_in_angle_excitation() {
        for lyapunov in [0, 1, 2] {
            compare(
                &mixed(Excitation::Angle),
                numerics(true, lyapunov),
                lyapunov,
                10,
            );
        }
    }

    #[test]
    fn members_give_the_bits_of_single_engines_without_recorder() {
        let n = Numerics {
            record: false,
            ..numerics(true, 2)
        };
        compare(&mixed(Excitation::Time), n, 2, 10);
    }

    /// Without the recorder a communication step is one piece. Over 600 mesh periods a
    /// chaotic member's variational tangent grows past 10⁵⁰ (its λ₁ sum passes
    /// ln 10⁵⁰ ≈ 115 in the first step), so it is renormalised inside the piece, at the
    /// bound of [`TANGENT_SQUARES`], lane by lane as the single engine does it.
    #[test]
    fn members_renormalise_a_long_pieces_tangent_as_single_engines_do() {
        let n = Numerics {
            record: false,
            ..numerics(true, 2)
        };
        let first = compare_steps(&mixed(Excitation::Time), n, 2, 2, 600.0);
        let bound = TANGENT_SQUARES.end().sqrt().ln();
        assert!(
            first.iter().any(|&s| s > bound),
            "no tangent grew past the bound in one piece: {first:?}"
        );
    }

    /// A member whose state overflows within a step (negative damping at a huge Eₙ) fails
    /// with the single engine's error: with location the non-finite substep's, without it
    /// the 64th substep's.
    #[test]
    fn members_going_non_finite_fail_as_single_engines_do() {
        let mut models = mixed(Excitation::Time);
        models[3] = gear(|p, _| {
            p.en = 1e306;
            p.xi = -0.3;
        });
        for locate in [true, false] {
            for lyapunov in [0, 1, 2] {
                compare(&models, numerics(locate, lyapunov), lyapunov, 4);
            }
        }
        let y0 = [models[3].rest_state([0.0; 2], [0.0; 2])];
        let mut e = Ensemble::new(&models[3..4], &y0, numerics(true, 0)).expect("an ensemble");
        e.step(3.0 * TAU / (models[3].params.omega * models[3].derived.omega_n));
        assert!(
            matches!(
                e.member(0).failure,
                Some(SlaveError::Solver(SolverError::NonFinite { .. }))
            ),
            "{:?}",
            e.member(0).failure
        );
    }

    #[test]
    fn mixed_excitation_adaptive_and_integrals_are_refused() {
        let mut models = mixed(Excitation::Time);
        let y0: Vec<[f64; NY]> = models
            .iter()
            .map(|m| m.rest_state([0.0; 2], [0.0; 2]))
            .collect();
        let adaptive = Numerics {
            adaptive: true,
            ..Numerics::default()
        };
        assert_eq!(
            Ensemble::new(&models, &y0, adaptive).err(),
            Some(EnsembleError::Adaptive)
        );
        let integrals = Numerics {
            integrals: true,
            ..Numerics::default()
        };
        assert_eq!(
            Ensemble::new(&models, &y0, integrals).err(),
            Some(EnsembleError::Integrals)
        );
        assert!(Ensemble::new(&models, &y0[1..], Numerics::default()).is_err());
        models[2] = mixed(Excitation::Angle)[2];
        assert_eq!(
            Ensemble::new(&models, &y0, Numerics::default()).err(),
            Some(EnsembleError::MixedExcitation)
        );
    }
}
