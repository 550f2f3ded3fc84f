//! A co-simulation slave: a model and its integration state behind a variable table.
//!
//! The FMI state machine, argument checks and range checks live in
//! [`crate::instance`]; a slave sees only validated calls.
#![forbid(unsafe_code)]

use crate::variables::ModelInfo;

/// What a slave reports when it cannot do what was asked.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SlaveError {
    /// The trajectory left the finite numbers or grew without bound.
    #[error(
        "the trajectory diverged during the step ({detail}); the state before the step is kept"
    )]
    Diverged {
        /// What was found.
        detail: String,
    },
    /// The integrator failed.
    #[error("the integrator failed: {0}; the state before the step is kept")]
    Solver(#[from] crate::solver::SolverError),
    /// A saved state could not be decoded.
    #[error("corrupted state payload: {0}")]
    Decode(String),
    /// A combination of parameter values that no single range check catches.
    #[error("{0}")]
    Inconsistent(String),
}

/// What a model's variable table ([`crate::model_table!`]) generates for its slave: the
/// reads and writes of each FMI type by value reference, the settable part of the state and
/// the copies. A [`Slave`] forwards its getters and setters here unless it overrides them.
pub trait Table {
    /// Current value of a Real variable of the table (NaN for other references).
    fn read_real(&self, vr: u32) -> f64;
    /// Current value of an Integer variable of the table (0 for other references).
    fn read_integer(&self, vr: u32) -> i32;
    /// Current value of a Boolean variable of the table (false for other references).
    fn read_boolean(&self, vr: u32) -> bool;
    /// Sets a Real variable; false (and nothing changes) unless it is a settable Real.
    fn write_real(&mut self, vr: u32, value: f64) -> bool;
    /// Sets an Integer variable; false unless it is a settable Integer.
    fn write_integer(&mut self, vr: u32, value: i32) -> bool;
    /// Sets a Boolean variable; false unless it is a settable Boolean.
    fn write_boolean(&mut self, vr: u32, value: bool) -> bool;
    /// Appends the fields and `state` places of the table, in declaration order.
    fn encode_table(&self, out: &mut Vec<u8>);
    /// Restores a payload that holds exactly what [`Table::encode_table`] writes: every
    /// field range-checked, then [`Slave::check_decoded`]; on error nothing changes.
    fn decode_table(&mut self, bytes: &[u8]) -> Result<(), SlaveError>;
    /// A fresh slave with start values.
    fn fresh(&self) -> Box<dyn Slave>;
    /// A copy of this slave (for changes that are checked before they are kept).
    fn boxed_clone(&self) -> Box<dyn Slave>;
}

/// A co-simulation slave. Value references passed in are known to exist and to have the
/// type of the method; values passed to setters are within the table's range. The getters,
/// setters and the state payload default to the table's ([`Table`]); a model writes its
/// dynamics and overrides only what its table does not hold.
pub trait Slave: Table + Send {
    /// The model's description (identifier, variable table).
    fn info(&self) -> &'static ModelInfo;
    /// Current value of a Real variable.
    fn get_real(&self, vr: u32) -> f64 {
        self.read_real(vr)
    }
    /// Current value of an Integer variable.
    fn get_integer(&self, vr: u32) -> i32 {
        self.read_integer(vr)
    }
    /// Current value of a Boolean variable.
    fn get_boolean(&self, vr: u32) -> bool {
        self.read_boolean(vr)
    }
    /// Sets a Real variable, then [`Slave::after_set`] if the table took it.
    fn set_real(&mut self, vr: u32, value: f64) {
        if self.write_real(vr, value) {
            self.after_set(vr);
        }
    }
    /// Sets an Integer variable, then [`Slave::after_set`] if the table took it.
    fn set_integer(&mut self, vr: u32, value: i32) {
        if self.write_integer(vr, value) {
            self.after_set(vr);
        }
    }
    /// Sets a Boolean variable, then [`Slave::after_set`] if the table took it.
    fn set_boolean(&mut self, vr: u32, value: bool) {
        if self.write_boolean(vr, value) {
            self.after_set(vr);
        }
    }
    /// What follows a set of the variable `vr` besides its field (e.g. the initial state
    /// rebuilt from changed start values); by default nothing.
    fn after_set(&mut self, _vr: u32) {}
    /// Checks a value already known to be in range against the other settings, for the
    /// sets the table alone cannot judge (e.g. a tunable switch that excludes another
    /// setting); says why not. By default every in-range value is accepted.
    fn check_set(&self, _vr: u32, _value: f64) -> Result<(), String> {
        Ok(())
    }
    /// The experiment's start time `[s]` (from `fmi2SetupExperiment`), told just before
    /// [`Slave::initialize`], for a model whose equations depend on absolute time (a
    /// set-point schedule). By default ignored.
    fn set_start_time(&mut self, _start_time: f64) {}
    /// Checks the parameters together and builds the initial state from the start values.
    fn initialize(&mut self) -> Result<(), SlaveError>;
    /// Checks, before any work, that a step of `h` seconds (positive and finite) is one
    /// this slave can take: says why not (e.g. more substeps than one call may take).
    fn check_step(&self, h: f64) -> Result<(), String>;
    /// Advances the state by `h` seconds; on error the state is left as it was.
    fn do_step(&mut self, h: f64) -> Result<(), SlaveError>;
    /// Appends the complete slave state to `out` (little-endian, pointer-free); by default
    /// the table's fields and `state` places.
    fn encode(&self, out: &mut Vec<u8>) {
        self.encode_table(out);
    }
    /// Restores the state written by [`Slave::encode`]; on error nothing changes.
    fn decode(&mut self, bytes: &[u8]) -> Result<(), SlaveError> {
        self.decode_table(bytes)
    }
    /// Checks a decoded state beyond the ranges of its fields (by default nothing): run on
    /// the copy [`Table::decode_table`] decodes into, before it is kept.
    fn check_decoded(&self) -> Result<(), SlaveError> {
        Ok(())
    }
    /// Whether [`Slave::initialize`] has built the initial state (set start values then no
    /// longer rebuild it).
    fn initialized(&self) -> bool;

    /// The Model Exchange side of the slave ([`crate::me`]); `None` for a model without it.
    fn model_exchange(&self) -> Option<&dyn crate::me::ModelExchange> {
        None
    }

    /// [`Slave::model_exchange`], to change the state.
    fn model_exchange_mut(&mut self) -> Option<&mut dyn crate::me::ModelExchange> {
        None
    }

    /// Warnings of the last successful step, each to be logged once (by default none).
    fn take_warnings(&mut self) -> Vec<String> {
        Vec::new()
    }

    /// Fails, naming the first one, unless every Real variable is a finite number. Values
    /// in range can still overflow or underflow what is derived from them (a module of
    /// 1e300 m, a mesh frequency of 1e-320): the instance runs this on every change it is
    /// asked for and refuses a change that fails it, so no variable is ever NaN or ±∞.
    fn check_outputs(&self) -> Result<(), String> {
        for v in self.info().variables {
            if v.ty == crate::variables::VarType::Real {
                let x = self.get_real(v.vr);
                if !x.is_finite() {
                    return Err(format!("{} = {x}", v.name));
                }
            }
        }
        Ok(())
    }
}

/// Fails unless `value` of the settable variable `v` lies in its range (Booleans always
/// do): run on every field of a decoded state.
pub fn check_range(v: &crate::variables::Variable, value: f64) -> Result<(), SlaveError> {
    if v.ty == crate::variables::VarType::Boolean || v.range.contains(value) {
        return Ok(());
    }
    if v.causality == crate::variables::Causality::Output {
        // The field of a settable output is its start value (any finite number).
        return Err(SlaveError::Decode("start values not finite".into()));
    }
    Err(SlaveError::Decode(format!(
        "{} = {value} outside {}",
        v.name, v.range
    )))
}

/// A value saved in a state payload: written by [`Writer`], read back by [`Reader`].
pub trait Codec: Sized {
    /// Appends the value.
    fn encode(&self, w: &mut Writer<'_>);
    /// Reads what [`Codec::encode`] wrote.
    fn decode(r: &mut Reader<'_>) -> Result<Self, SlaveError>;
}

impl Codec for f64 {
    fn encode(&self, w: &mut Writer<'_>) {
        w.f64(*self);
    }
    fn decode(r: &mut Reader<'_>) -> Result<Self, SlaveError> {
        r.f64()
    }
}

impl Codec for i32 {
    fn encode(&self, w: &mut Writer<'_>) {
        w.i32(*self);
    }
    fn decode(r: &mut Reader<'_>) -> Result<Self, SlaveError> {
        r.i32()
    }
}

impl Codec for bool {
    fn encode(&self, w: &mut Writer<'_>) {
        w.bool(*self);
    }
    fn decode(r: &mut Reader<'_>) -> Result<Self, SlaveError> {
        r.bool()
    }
}

/// Little-endian writer for state payloads.
#[derive(Debug)]
pub struct Writer<'a> {
    out: &'a mut Vec<u8>,
}

impl<'a> Writer<'a> {
    /// Writes into `out`.
    pub fn new(out: &'a mut Vec<u8>) -> Self {
        Self { out }
    }
    fn bytes(&mut self, b: &[u8]) {
        self.out.extend_from_slice(b);
    }
    /// Writes an f64.
    pub fn f64(&mut self, v: f64) {
        self.bytes(&v.to_le_bytes());
    }
    /// Writes f64s.
    pub fn f64s(&mut self, v: &[f64]) {
        for x in v {
            self.f64(*x);
        }
    }
    /// Writes an i32.
    pub fn i32(&mut self, v: i32) {
        self.bytes(&v.to_le_bytes());
    }
    /// Writes a u64.
    pub fn u64(&mut self, v: u64) {
        self.bytes(&v.to_le_bytes());
    }
    /// Writes a text as its length (u64) and UTF-8 bytes.
    pub fn text(&mut self, v: &str) {
        self.u64(v.len() as u64);
        self.bytes(v.as_bytes());
    }
    /// Writes a bool as one byte.
    pub fn bool(&mut self, v: bool) {
        self.bytes(&[u8::from(v)]);
    }
}

/// Little-endian reader for state payloads; every read checks the length.
#[derive(Debug)]
pub struct Reader<'a> {
    rest: &'a [u8],
}

impl<'a> Reader<'a> {
    /// Reads from `bytes`.
    pub fn new(bytes: &'a [u8]) -> Self {
        Self { rest: bytes }
    }
    /// The bytes not read yet.
    pub fn rest(&self) -> &'a [u8] {
        self.rest
    }
    fn take<const K: usize>(&mut self) -> Result<[u8; K], SlaveError> {
        if self.rest.len() < K {
            return Err(SlaveError::Decode(format!(
                "payload ends {} bytes early",
                K - self.rest.len()
            )));
        }
        let (head, tail) = self.rest.split_at(K);
        self.rest = tail;
        let mut a = [0u8; K];
        a.copy_from_slice(head);
        Ok(a)
    }
    /// Reads an f64.
    pub fn f64(&mut self) -> Result<f64, SlaveError> {
        Ok(f64::from_le_bytes(self.take::<8>()?))
    }
    /// Reads `out.len()` f64s.
    pub fn f64s(&mut self, out: &mut [f64]) -> Result<(), SlaveError> {
        for x in out {
            *x = self.f64()?;
        }
        Ok(())
    }
    /// Reads an i32.
    pub fn i32(&mut self) -> Result<i32, SlaveError> {
        Ok(i32::from_le_bytes(self.take::<4>()?))
    }
    /// Reads a u64.
    pub fn u64(&mut self) -> Result<u64, SlaveError> {
        Ok(u64::from_le_bytes(self.take::<8>()?))
    }
    /// Reads what [`Writer::text`] wrote.
    pub fn text(&mut self) -> Result<String, SlaveError> {
        let n = self.u64()?;
        if n > self.rest.len() as u64 {
            return Err(SlaveError::Decode(format!(
                "text of {n} bytes past the payload's end"
            )));
        }
        let (head, tail) = self.rest.split_at(n as usize);
        self.rest = tail;
        String::from_utf8(head.to_vec()).map_err(|_| SlaveError::Decode("text not UTF-8".into()))
    }
    /// Reads a bool byte (0 or 1).
    pub fn bool(&mut self) -> Result<bool, SlaveError> {
        match self.take::<1>()?[0] {
            0 => Ok(false),
            1 => Ok(true),
            b => Err(SlaveError::Decode(format!("boolean byte {b}"))),
        }
    }
    /// Fails unless every byte was read.
    pub fn finish(self) -> Result<(), SlaveError> {
        if self.rest.is_empty() {
            Ok(())
        } else {
            Err(SlaveError::Decode(format!(
                "{} trailing bytes",
                self.rest.len()
            )))
        }
    }
}
