//! Native throughput of the CombiningGear slave: mesh periods per second at
//! `steps_per_period = 128`, one `do_step` per mesh period, no FMI layer.
//!
//! `cargo run --release --bin bench_native [-- PERIODS [--default-only]]`, or
//! `-- --plane N` for the native plane loop (the harness's baseline), or
//! `-- --ensemble [PERIODS [UNIT [LYAPUNOV [CELLS]]]]` for one core's throughput on a block
//! of 16 cells, cell by cell through the slave against ensembles in SIMD lanes (UNIT:
//! single, scalar, avx2, avx2x2 (AVX2, 8 members per group), avx512 or all, the default; LYAPUNOV: 0, 1 or 2, default all
//! three; CELLS: low, En 0.1–0.6 × ω 0.7–0.9, the default; strip, Fig. 5's En 1.2–2.5 at
//! ω = 0.78; bench, the bench plane's En 0.3–1.6 × b 0–0.12), with the share of the
//! members' substeps that contact location cut. Prints one line per configuration; it measures and asserts nothing.

use combining_gear::engine::Numerics;
use combining_gear::ensemble::Ensemble;
use combining_gear::gear::{GearSlave, GearVar};
use combining_gear::model::{GearParameters, Loads, ReducedGear, NY};
use combining_gear::simd::Unit;
use combining_gear::slave::Slave;
use std::f64::consts::TAU;
use std::time::Instant;

/// A block of 16 cells of `--ensemble`.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Cells {
    /// En 0.1–0.6 × ω 0.7–0.9, 4 × 4 (the default).
    Low,
    /// Fig. 5's strip: En 1.2–2.5 at ω = 0.78, ξ = 0.01, b = 0.093, m_k = 0.08.
    Strip,
    /// The bench plane's ranges: En 0.3–1.6 × b 0–0.12, 4 × 4.
    Bench,
}

impl Cells {
    fn parse(s: &str) -> Option<Self> {
        match s {
            "low" => Some(Self::Low),
            "strip" => Some(Self::Strip),
            "bench" => Some(Self::Bench),
            _ => None,
        }
    }

    fn describe(self) -> &'static str {
        match self {
            Self::Low => "En 0.1-0.6 x omega 0.7-0.9",
            Self::Strip => "En 1.2-2.5 at omega 0.78, xi 0.01, b 0.093, mk 0.08 (Fig. 5's strip)",
            Self::Bench => "En 0.3-1.6 x b 0-0.12 (the bench plane's ranges)",
        }
    }

    /// The mesh frequency whose period is one `step` of the ensembles.
    fn nominal_omega(self) -> f64 {
        match self {
            Self::Low => 0.8,
            Self::Strip => 0.78,
            Self::Bench => 1.0,
        }
    }

    /// The 16 cells' parameters.
    fn params(self) -> Vec<GearParameters> {
        let d = GearParameters::default();
        (0..16)
            .map(|i| {
                let (ix, iy) = (i % 4, i / 4);
                let (fx, fy) = (ix as f64 / 3.0, iy as f64 / 3.0);
                match self {
                    Self::Low => GearParameters {
                        en: 0.1 + 0.5 * fx,
                        omega: 0.7 + 0.2 * fy,
                        ..d
                    },
                    Self::Strip => GearParameters {
                        en: 1.2 + 1.3 * i as f64 / 15.0,
                        omega: 0.78,
                        xi: 0.01,
                        b: 0.093,
                        mk: 0.08,
                        ..d
                    },
                    Self::Bench => GearParameters {
                        en: 0.3 + 1.3 * fx,
                        b: 0.12 * fy,
                        ..d
                    },
                }
            })
            .collect()
    }
}

/// Cell by cell through the slave, one `do_step` per mesh period: mesh periods/s.
fn block_single(cells: Cells, periods: u32, lyapunov: i32) -> f64 {
    let t0 = Instant::now();
    let mut checksum = 0.0;
    let list = cells.params();
    for p in &list {
        let mut s = GearSlave::new();
        for (var, v) in [
            (GearVar::En, p.en),
            (GearVar::Omega, p.omega),
            (GearVar::Xi, p.xi),
            (GearVar::B, p.b),
            (GearVar::Mk, p.mk),
        ] {
            s.set_real(var as u32, v);
        }
        s.set_integer(GearVar::Lyapunov as u32, lyapunov);
        if s.initialize().is_err() {
            continue;
        }
        let h = s.get_real(GearVar::MeshPeriod as u32);
        for _ in 0..periods {
            if s.do_step(h).is_err() {
                break;
            }
        }
        checksum += s.get_real(GearVar::Delta13 as u32);
    }
    let dt = t0.elapsed().as_secs_f64();
    std::hint::black_box(checksum);
    list.len() as f64 * f64::from(periods) / dt
}

/// The same cells as members of ensembles on `unit` (with `wide`, AVX2 in groups of 8
/// members: two registers per value), one `step` per nominal mesh period
/// ([`Cells::nominal_omega`]): (mesh periods/s over all members, located share of the
/// substeps).
fn block_ensemble(cells: Cells, periods: u32, lyapunov: i32, unit: Unit, wide: bool) -> (f64, f64) {
    let models: Vec<ReducedGear> = cells
        .params()
        .into_iter()
        .map(|p| ReducedGear::new(p, Loads::default()))
        .collect();
    let y0: Vec<[f64; NY]> = models
        .iter()
        .map(|m| m.rest_state([0.0; 2], [0.0; 2]))
        .collect();
    let numerics = Numerics {
        lyapunov,
        ..Numerics::default()
    };
    let Ok(ens) = Ensemble::new(&models, &y0, numerics) else {
        return (f64::NAN, f64::NAN);
    };
    let mut ens = ens.with_unit(unit);
    let h = TAU / (cells.nominal_omega() * models[0].derived.omega_n);
    let t0 = Instant::now();
    for _ in 0..periods {
        if wide {
            ens.step_lanes::<8>(Unit::Avx2, h);
        } else {
            ens.step(h);
        }
    }
    let dt = t0.elapsed().as_secs_f64();
    let covered: f64 = models
        .iter()
        .map(|m| f64::from(periods) * h * m.derived.omega_n * m.params.omega / TAU)
        .sum();
    std::hint::black_box(ens.member(0).engine.z[9]);
    let (located, accepted) = ens.members().iter().fold((0, 0), |(l, a), m| {
        let s = &m.engine.integrator.stats;
        (l + s.located_crossings, a + s.accepted_steps)
    });
    // A located substep is accepted as two pieces.
    let share = located as f64 / (accepted - located).max(1) as f64;
    (covered / dt, share)
}

fn ensemble_main(cells: Cells, periods: u32, which: &str, only: Option<i32>) {
    println!(
        "one core, 16 cells ({}), {periods} periods each, steps_per_period = 128, locate_contacts = true; widest unit: {:?}, ensembles by default on: {:?}",
        cells.describe(),
        Unit::best(),
        Unit::for_ensembles()
    );
    let units: Vec<Unit> = [Unit::Scalar, Unit::Avx2, Unit::Avx512]
        .into_iter()
        .filter(|u| u.available())
        .filter(|u| which == "all" || format!("{u:?}").eq_ignore_ascii_case(which))
        .collect();
    for (lyapunov, label) in [
        (0, "lyapunov = 0"),
        (1, "lyapunov = 1"),
        (2, "lyapunov = 2"),
    ] {
        if only.is_some_and(|l| l != lyapunov) {
            continue;
        }
        if which == "all" || which == "single" {
            let single = block_single(cells, periods, lyapunov);
            println!("{label}: cell by cell (GearSlave)        {single:>10.0} mesh periods/s");
        }
        for &unit in &units {
            let (rate, share) = block_ensemble(cells, periods, lyapunov, unit, false);
            println!(
                "{label}: ensemble, {:<7} ({} lanes)   {rate:>10.0} mesh periods/s   ({:.2} % of member-substeps located)",
                format!("{unit:?}"),
                unit.lanes(),
                100.0 * share
            );
        }
        if (which == "all" || which == "avx2x2") && Unit::Avx2.available() {
            let (rate, _) = block_ensemble(cells, periods, lyapunov, Unit::Avx2, true);
            println!(
                "{label}: ensemble, Avx2 x 2 (8 members per group) {rate:>10.0} mesh periods/s"
            );
        }
    }
}

fn run(label: &str, periods: u32, setup: impl Fn(&mut GearSlave)) {
    let mut best = f64::INFINITY;
    let mut last = 0.0;
    for _ in 0..3 {
        let mut s = GearSlave::new();
        setup(&mut s);
        if let Err(e) = s.initialize() {
            eprintln!("{label}: initialisation failed: {e}");
            return;
        }
        let h = s.get_real(GearVar::MeshPeriod as u32);
        let t0 = Instant::now();
        for _ in 0..periods {
            if let Err(e) = s.do_step(h) {
                eprintln!("{label}: {e}");
                return;
            }
            last = s.get_real(GearVar::Delta13 as u32);
        }
        best = best.min(t0.elapsed().as_secs_f64());
    }
    println!("{label:<44} {:>10.0} mesh periods/s   (best of 3 x {periods} periods; last delta13 = {last:.6})", f64::from(periods) / best);
}

/// Periods before the recorded window with λ₁ already on (the harness's `LLE_WARMUP`).
const WARMUP: u32 = 20;

/// The native plane loop: an n × n plane of En × b over [0.3, 1.6] × [0, 0.12] (the paper's
/// Fig. 4 ranges, as `scripts/bench_plane.py`) with
/// `transient` + `record` periods per cell, fixed initial state, the Poincaré recorder on,
/// λ₁ (if `lyapunov` > 0) switched on `WARMUP` periods before the recorded window,
/// cells shared by `threads` threads. Returns (cells/s, mesh periods/s).
fn plane(n: usize, transient: u32, record: u32, lyapunov: i32, threads: usize) -> (f64, f64) {
    let cells: Vec<(f64, f64)> = (0..n * n)
        .map(|i| {
            let (ix, iy) = (i % n, i / n);
            (
                0.3 + (ix as f64 + 0.5) * 1.3 / n as f64,
                (iy as f64 + 0.5) * 0.12 / n as f64,
            )
        })
        .collect();
    let t0 = Instant::now();
    std::thread::scope(|scope| {
        for chunk in cells.chunks(cells.len().div_ceil(threads)) {
            scope.spawn(move || {
                let mut checksum = 0.0;
                for &(en, b) in chunk {
                    let mut s = GearSlave::new();
                    s.set_real(GearVar::En as u32, en);
                    s.set_real(GearVar::B as u32, b);
                    s.set_boolean(GearVar::RecordPoincare as u32, true);
                    if s.initialize().is_err() {
                        continue;
                    }
                    let h = s.get_real(GearVar::MeshPeriod as u32);
                    // As the harness does: λ₁ off for the transient but its last WARMUP
                    // periods, then on for those and the recorded window.
                    let warm = WARMUP.min(transient);
                    for (periods, switch_on) in
                        [(transient - warm, false), (warm, true), (record, false)]
                    {
                        if switch_on {
                            s.set_integer(GearVar::Lyapunov as u32, lyapunov);
                        }
                        let mut left = periods;
                        while left > 0 {
                            let k = left.min(128);
                            if s.do_step(f64::from(k) * h).is_err() {
                                break;
                            }
                            checksum += s.get_real(1001);
                            left -= k;
                        }
                    }
                }
                checksum
            });
        }
    });
    let dt = t0.elapsed().as_secs_f64();
    let c = (n * n) as f64;
    (c / dt, c * f64::from(transient + record) / dt)
}

fn main() {
    if let Some(pos) = std::env::args().position(|a| a == "--ensemble") {
        let periods: u32 = std::env::args()
            .nth(pos + 1)
            .and_then(|a| a.parse().ok())
            .unwrap_or(200);
        let which = std::env::args()
            .nth(pos + 2)
            .unwrap_or_else(|| "all".into());
        let only = std::env::args().nth(pos + 3).and_then(|a| a.parse().ok());
        let cells = std::env::args()
            .nth(pos + 4)
            .and_then(|a| Cells::parse(&a))
            .unwrap_or(Cells::Low);
        ensemble_main(cells, periods, &which, only);
        return;
    }
    if let Some(pos) = std::env::args().position(|a| a == "--plane") {
        let n: usize = std::env::args()
            .nth(pos + 1)
            .and_then(|a| a.parse().ok())
            .unwrap_or(40);
        let threads = std::thread::available_parallelism().map_or(2, |p| p.get());
        for lyapunov in [0, 2] {
            let (cells, periods) = plane(n, 300, 200, lyapunov, threads);
            println!(
                "native plane {n}x{n}, 300 + 200 periods, lyapunov = {lyapunov}, {threads} threads: {cells:.1} cells/s, {periods:.0} mesh periods/s; 150x150 would take {:.1} min",
                22_500.0 / cells / 60.0
            );
        }
        return;
    }
    let periods: u32 = std::env::args()
        .nth(1)
        .and_then(|a| a.parse().ok())
        .unwrap_or(20_000);
    println!("native GearSlave, steps_per_period = 128, one do_step per mesh period");
    run("fixed, locate_contacts = true (default)", periods, |_| {});
    if std::env::args()
        .nth(2)
        .is_some_and(|a| a == "--default-only")
    {
        return;
    }
    run("fixed, locate_contacts = false", periods, |s| {
        s.set_boolean(GearVar::LocateContacts as u32, false)
    });
    run("fixed + lyapunov = 1 (two-trajectory)", periods / 4, |s| {
        s.set_integer(GearVar::Lyapunov as u32, 1)
    });
    run("fixed + lyapunov = 2 (variational)", periods / 4, |s| {
        s.set_integer(GearVar::Lyapunov as u32, 2)
    });
    run("adaptive, tolerance = 1e-8", periods / 4, |s| {
        s.set_boolean(GearVar::Adaptive as u32, true)
    });
}
