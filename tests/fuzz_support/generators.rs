//! The argument generators: choices from the source (a number below n, a chance, one of
//! a list), and the values the fuzzer passes — times, value references, Reals and Integers
//! near the start value, at the ends of the range or among the values that break things,
//! counts, pointers (sometimes NULL, dangling with a count of 0), FMU-state slots, and
//! serialized states (valid, truncated, bit-flipped, random, re-checksummed, forged).

use super::driver::Fuzzer;
use super::format::*;
use super::reference::*;
use super::trace::show;
use combining_gear::fmi2::types::*;
use combining_gear::variables::{Bound, Start, VarType, Variable};
use std::ptr::{null, null_mut};

use fmi2Status::{fmi2Error as ERROR, fmi2OK as OK};

pub(crate) fn next_up(x: f64) -> f64 {
    if x.is_nan() || x == f64::INFINITY {
        return x;
    }
    if x == 0.0 {
        return f64::from_bits(1);
    }
    let b = x.to_bits();
    f64::from_bits(if x > 0.0 { b + 1 } else { b - 1 })
}

pub(crate) fn next_down(x: f64) -> f64 {
    -next_up(-x)
}

/// Reals that break things: NaNs, infinities, signed zeros, the extremes.
pub(crate) const SPECIAL_REALS: [f64; 16] = [
    f64::NAN,
    -f64::NAN,
    f64::INFINITY,
    f64::NEG_INFINITY,
    0.0,
    -0.0,
    f64::MIN_POSITIVE,
    5e-324,
    -5e-324,
    f64::MAX,
    f64::MIN,
    1e300,
    -1e300,
    1e-300,
    1e18,
    -1.0,
];

pub(crate) const SPECIAL_INTS: [i32; 10] =
    [0, 1, -1, 2, 3, i32::MIN, i32::MAX, 1_000_001, -128, 100_001];

impl Fuzzer<'_> {
    pub(crate) fn below(&mut self, n: u64) -> u64 {
        if n <= 1 {
            return 0;
        }
        self.src.below(n)
    }

    pub(crate) fn chance(&mut self, percent: u64) -> bool {
        self.below(100) < percent
    }

    pub(crate) fn pick<T: Copy>(&mut self, xs: &[T]) -> T {
        xs[self.below(xs.len() as u64) as usize]
    }

    pub(crate) fn unit(&mut self) -> f64 {
        (self.src.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }

    /// Whether the source has run dry.
    pub fn exhausted(&self) -> bool {
        self.src.exhausted()
    }

    /// A time: mostly ordinary, sometimes one that breaks things.
    pub(crate) fn some_time(&mut self, around: f64) -> f64 {
        match self.below(100) {
            0..=49 => around,
            50..=74 => around + self.pick(&[1.0, 0.5, 1e-3, 3.0, -1.0, 100.0]),
            75..=84 => self.pick(&[-2.5, 1e6, 1e300, -1e300, f64::MAX, 5e-324]),
            _ => self.pick(&SPECIAL_REALS),
        }
    }

    /// A value reference: mostly one of the model's (scalars more than recorder slots),
    /// sometimes another model's or none at all.
    pub(crate) fn some_vr(&mut self, m: usize, ty: Option<VarType>) -> u32 {
        let vars = self.models[m].info.variables;
        match self.below(100) {
            0..=79 => {
                let scalars: Vec<&Variable> = vars
                    .iter()
                    .filter(|v| {
                        v.vr < 1000 && ty.map_or(true, |t| v.ty == t || self.src.below(4) == 0)
                    })
                    .collect();
                if scalars.is_empty() {
                    return 1;
                }
                scalars[self.below(scalars.len() as u64) as usize].vr
            }
            80..=86 => vars[self.below(vars.len() as u64) as usize].vr,
            87..=90 => {
                let o = self.models[1 - m].info.variables;
                o[self.below(o.len() as u64) as usize].vr
            }
            _ => self.pick(&[
                0,
                34,
                39,
                43,
                49,
                75,
                89,
                1000,
                1513,
                1257,
                4096,
                u32::MAX,
                0x8000_0000,
            ]),
        }
    }

    pub(crate) fn some_real(&mut self, v: Option<&Variable>) -> f64 {
        let start = match v.map(|v| v.start) {
            Some(Start::Real(x)) => x,
            _ => 1.0,
        };
        match self.below(100) {
            0..=59 => {
                if start == 0.0 {
                    2.0 * self.unit() - 1.0
                } else {
                    start * (0.6 + 1.2 * self.unit())
                }
            }
            60..=71 => {
                let ends: Vec<f64> = v
                    .into_iter()
                    .flat_map(|v| [v.range.min, v.range.max])
                    .filter_map(|b| match b {
                        Bound::None => None,
                        Bound::Inclusive(x) | Bound::Exclusive(x) => Some(x),
                    })
                    .collect();
                if ends.is_empty() {
                    return self.pick(&SPECIAL_REALS);
                }
                let e = self.pick(&ends);
                match self.below(3) {
                    0 => e,
                    1 => next_up(e),
                    _ => next_down(e),
                }
            }
            72..=89 => self.pick(&SPECIAL_REALS),
            _ => f64::from_bits(self.src.next_u64()),
        }
    }

    pub(crate) fn some_int(&mut self, v: Option<&Variable>) -> i32 {
        let start = match v.map(|v| v.start) {
            Some(Start::Integer(x)) => x,
            _ => 1,
        };
        match self.below(100) {
            0..=54 => start.saturating_add(self.below(9) as i32 - 4).max(0),
            55..=59 => start.saturating_mul(2),
            60..=74 => {
                let (lo, hi) = v.map_or((0.0, 1.0), |v| {
                    let e = |b: Bound| match b {
                        Bound::Inclusive(x) | Bound::Exclusive(x) => x,
                        Bound::None => 0.0,
                    };
                    (e(v.range.min), e(v.range.max))
                });
                let e = self.pick(&[lo, hi]) as i32;
                e.saturating_add(self.below(3) as i32 - 1)
            }
            75..=89 => self.pick(&SPECIAL_INTS),
            _ => self.src.next_u64() as i32,
        }
    }

    /// How many values: mostly one, sometimes none or many.
    pub(crate) fn some_count(&mut self) -> usize {
        match self.below(100) {
            0..=54 => 1,
            55..=84 => 2 + self.below(4) as usize,
            85..=91 => 0,
            _ => 6 + self.below(20) as usize,
        }
    }

    /// A pointer argument for `n` elements at `p`: usually `p`; NULL now and then; for a
    /// count of 0 also a dangling pointer (never dereferenced: the count is 0).
    pub(crate) fn some_ptr<T>(&mut self, p: *const T, n: usize) -> (*const T, bool) {
        if n == 0 {
            return match self.below(3) {
                0 => (null(), false),
                1 => (std::ptr::NonNull::<T>::dangling().as_ptr(), false),
                _ => (p, false),
            };
        }
        if self.chance(6) {
            (null(), true)
        } else {
            (p, false)
        }
    }

    /// The out-slot of a get/deserialize: a fresh NULL (a new handle), or a live handle
    /// to be reused, or (`null_slot`) no slot at all.
    pub(crate) fn some_slot(&mut self) -> (fmi2FMUstate, bool) {
        if self.chance(5) {
            return (null_mut(), true);
        }
        if !self.handles.is_empty() && self.chance(25) {
            let k = self.below(self.handles.len() as u64) as usize;
            return (self.handles[k].ptr, false);
        }
        (null_mut(), false)
    }

    /// A serialized state for `fmi2DeSerializeFMUstate` and what the reference expects of
    /// it: (bytes, expectation, forged, description).
    pub(crate) fn some_state_bytes(
        &mut self,
        m: usize,
        me: bool,
    ) -> (Vec<u8>, Expect, bool, String) {
        let live: Vec<usize> = (0..self.handles.len()).collect();
        let base = if !live.is_empty() && self.chance(80) {
            let k = self.pick(&live);
            (
                self.handles[k].bytes.clone(),
                self.handles[k].model,
                self.handles[k].me,
            )
        } else {
            let mm = if self.chance(80) { m } else { 1 - m };
            let mme = if self.chance(85) { me } else { !me };
            (self.models[mm].fresh_of(mme).to_vec(), mm, mme)
        };
        let (mut b, bm, bme) = base;
        let own = if bm == m && bme == me {
            Expect::Is(OK)
        } else {
            Expect::Is(ERROR)
        };
        match self.below(100) {
            0..=39 => (b, own, false, format!("a state of model {bm}")),
            40..=47 => {
                let n = self.below(b.len() as u64) as usize;
                b.truncate(n);
                (b, Expect::Is(ERROR), false, format!("truncated to {n}"))
            }
            48..=51 => {
                let n = 1 + self.below(16) as usize;
                let extra = self.src.bytes(n);
                b.extend_from_slice(&extra);
                (b, Expect::Is(ERROR), false, "extended".into())
            }
            52..=59 => {
                let at = self.below(b.len() as u64) as usize;
                let bit = 1u8 << self.below(8);
                b[at] ^= bit;
                (b, Expect::Is(ERROR), false, format!("bit flip at {at}"))
            }
            60..=65 => {
                let n = self.below(b.len() as u64 * 2) as usize;
                let r = self.src.bytes(n);
                (r, Expect::Is(ERROR), false, format!("{n} random bytes"))
            }
            66..=71 => {
                // A header field edited and the checksum recomputed: still refused.
                let (at, what) = self.pick(&[
                    (4usize, "version"),
                    (8, "GUID hash"),
                    (16, "length"),
                    (0, "magic"),
                ]);
                b[at] ^= 1 << self.below(8);
                reseal(&mut b);
                (
                    b,
                    Expect::Is(ERROR),
                    false,
                    format!("{what} edited, resealed"),
                )
            }
            72..=75 => {
                // Payload shortened or lengthened with a consistent length field.
                let n = b.len() - HEADER_LEN - 8;
                let keep = self.below(n as u64) as usize;
                let grow = self.chance(50);
                let mut body = b[..HEADER_LEN + if grow { n } else { keep }].to_vec();
                if grow {
                    let n = 1 + self.below(8) as usize;
                    body.extend(self.src.bytes(n));
                }
                let len = (body.len() - HEADER_LEN) as u64;
                body[16..24].copy_from_slice(&len.to_le_bytes());
                body.extend_from_slice(&[0; 8]);
                reseal(&mut body);
                (
                    body,
                    Expect::Is(ERROR),
                    false,
                    format!(
                        "payload {} to {len}, resealed",
                        if grow { "grown" } else { "cut" }
                    ),
                )
            }
            _ => {
                // Forged: a field of the payload overwritten, the checksum recomputed. The
                // decoder may accept it (a value in range) or not.
                let desc = self.forge(&mut b);
                reseal(&mut b);
                let want = if bm == m {
                    Expect::OkOrError
                } else {
                    Expect::Is(ERROR)
                };
                (b, want, true, format!("forged: {desc}"))
            }
        }
    }

    /// Overwrites one field of the payload of `b` with a value that breaks things.
    pub(crate) fn forge(&mut self, b: &mut [u8]) -> String {
        let payload = HEADER_LEN..b.len() - 8;
        let kinds = self.below(100);
        if kinds < 15 {
            // The instance fields: state code and times.
            let k = self.below(5) as usize;
            if k == 0 {
                let code = self.pick(&[0, 1, 2, 3, 4, 5, 6, 7, -1, i32::MAX]);
                b[STATE_CODE_AT..STATE_CODE_AT + 4].copy_from_slice(&code.to_le_bytes());
                return format!("state code {code}");
            }
            let x = self.pick(&SPECIAL_REALS);
            let at = TIME_AT + 8 * (k - 1);
            b[at..at + 8].copy_from_slice(&x.to_le_bytes());
            return format!("time field {} = {}", k - 1, show(x));
        }
        let n = payload.len();
        if kinds < 80 {
            // An f64 somewhere in the slave's part: every offset, since the fields are not
            // all 8-aligned.
            let at = FIELDS_END + self.below((n - (FIELDS_END - HEADER_LEN) - 8) as u64) as usize;
            let old = f64::from_le_bytes(b[at..at + 8].try_into().expect("8"));
            let x = match self.below(4) {
                0 => self.pick(&SPECIAL_REALS),
                1 => old * self.pick(&[1e8, 1e12, 1e100, -1.0, 1e-8, 2.0]),
                2 => next_up(old),
                _ => f64::from_bits(self.src.next_u64()),
            };
            b[at..at + 8].copy_from_slice(&x.to_le_bytes());
            return format!("f64 at {at}: {} -> {}", show(old), show(x));
        }
        if kinds < 92 {
            let at = FIELDS_END + self.below((n - (FIELDS_END - HEADER_LEN) - 4) as u64) as usize;
            let x = self.pick(&SPECIAL_INTS);
            b[at..at + 4].copy_from_slice(&x.to_le_bytes());
            return format!("i32 at {at} = {x}");
        }
        let at = HEADER_LEN + self.below(n as u64) as usize;
        let x = self.pick(&[0u8, 1, 2, 0x7f, 0x80, 0xff]);
        b[at] = x;
        format!("byte at {at} = {x}")
    }
}
