//! Native throughput of the CombiningGear slave: mesh periods per second at
//! `steps_per_period = 128`, one `do_step` per mesh period, no FMI layer.
//!
//! `cargo run --release --bin bench_native [-- PERIODS [--default-only]]`, or
//! `-- --plane N` for the native plane loop (the harness's baseline). Prints one line per
//! configuration; it measures and asserts nothing.

use combining_gear::gear::{GearSlave, GearVar};
use combining_gear::slave::Slave;
use std::time::Instant;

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
