//! The counters of a run, added over seeds and printed as a report; the short runs of
//! `cargo test` check them to see that a run was not vacuous.

use crate::oracle::Function as F;
use std::fmt::Write as _;
use std::time::Duration;

/// Counters of one run.
#[derive(Debug, Clone)]
pub struct Stats {
    /// Fuzzed calls (the random ones).
    pub calls: u64,
    /// Fuzzed calls per function ([`F::ALL`] order).
    pub per_function: [u64; F::COUNT],
    /// Fuzzed calls that returned fmi2OK per function.
    pub ok_per_function: [u64; F::COUNT],
    /// Statuses returned: OK, Warning, Discard, Error, Fatal, Pending.
    pub by_status: [u64; 6],
    /// Calls made by the checks (snapshots, reads for the step-size model).
    pub check_calls: u64,
    /// Instances created.
    pub instances: u64,
    /// Valid steps that succeeded.
    pub steps_ok: u64,
    /// Steps refused (bad arguments, too many substeps).
    pub steps_refused: u64,
    /// Steps whose integration failed (Error state).
    pub steps_failed: u64,
    /// Mesh periods simulated by successful steps (estimate from `mesh_period`).
    pub periods: f64,
    /// Serialized states tried in fmi2DeSerializeFMUstate.
    pub states_tried: u64,
    /// Forged (re-checksummed, edited) states that were accepted.
    pub forged_accepted: u64,
    /// Forged states tried.
    pub forged_tried: u64,
    /// States visited (by code).
    pub states_seen: [u64; 9],
    /// Inputs (runs or libFuzzer inputs).
    pub inputs: u64,
    /// The slowest fuzzed call and its duration.
    pub slowest: (Duration, String),
}

impl Default for Stats {
    fn default() -> Self {
        Self {
            calls: 0,
            per_function: [0; F::COUNT],
            ok_per_function: [0; F::COUNT],
            by_status: [0; 6],
            check_calls: 0,
            instances: 0,
            steps_ok: 0,
            steps_refused: 0,
            steps_failed: 0,
            periods: 0.0,
            states_tried: 0,
            forged_accepted: 0,
            forged_tried: 0,
            states_seen: [0; 9],
            inputs: 0,
            slowest: (Duration::ZERO, String::new()),
        }
    }
}

impl Stats {
    /// Adds another run's counters.
    pub fn add(&mut self, o: &Stats) {
        self.calls += o.calls;
        for k in 0..F::COUNT {
            self.per_function[k] += o.per_function[k];
            self.ok_per_function[k] += o.ok_per_function[k];
        }
        for k in 0..6 {
            self.by_status[k] += o.by_status[k];
        }
        for k in 0..9 {
            self.states_seen[k] += o.states_seen[k];
        }
        self.check_calls += o.check_calls;
        self.instances += o.instances;
        self.steps_ok += o.steps_ok;
        self.steps_refused += o.steps_refused;
        self.steps_failed += o.steps_failed;
        self.periods += o.periods;
        self.states_tried += o.states_tried;
        self.forged_accepted += o.forged_accepted;
        self.forged_tried += o.forged_tried;
        self.inputs += o.inputs;
        if o.slowest.0 > self.slowest.0 {
            self.slowest = o.slowest.clone();
        }
    }

    /// A few lines for a report.
    pub fn report(&self) -> String {
        let mut s = String::new();
        let _ = writeln!(
            s,
            "{} fuzzed calls ({} more by the checks), {} inputs, {} instances",
            self.calls, self.check_calls, self.inputs, self.instances
        );
        let _ = writeln!(
            s,
            "statuses: ok {}, discard {}, error {} (warning {}, fatal {}, pending {})",
            self.by_status[0],
            self.by_status[2],
            self.by_status[3],
            self.by_status[1],
            self.by_status[4],
            self.by_status[5]
        );
        let _ = writeln!(
            s,
            "steps: {} ok ({:.0} mesh periods), {} refused, {} failed into Error",
            self.steps_ok, self.periods, self.steps_refused, self.steps_failed
        );
        let _ = writeln!(
            s,
            "serialized states tried: {}, forged {} (accepted {})",
            self.states_tried, self.forged_tried, self.forged_accepted
        );
        let _ = writeln!(
            s,
            "states visited: Instantiated {}, InitializationMode {}, StepComplete {}, Terminated {}, Error {}, EventMode {}, ContinuousTimeMode {}",
            self.states_seen[0],
            self.states_seen[1],
            self.states_seen[2],
            self.states_seen[5],
            self.states_seen[6],
            self.states_seen[7],
            self.states_seen[8]
        );
        let _ = write!(s, "per function (calls/ok):");
        for f in F::ALL {
            let k = f.index();
            let _ = write!(
                s,
                " {}={}/{}",
                &f.name()[4..],
                self.per_function[k],
                self.ok_per_function[k]
            );
        }
        let _ = writeln!(s);
        let _ = writeln!(
            s,
            "slowest call: {:.3} s: {}",
            self.slowest.0.as_secs_f64(),
            self.slowest.1
        );
        s
    }
}
