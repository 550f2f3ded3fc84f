//! The FMU-state functions: get (new or reused handle), set, free, size, serialize and
//! deserialize, and the input of the coverage-guided deserialize target.

use crate::fuzz_support::driver::Fuzzer;
use crate::fuzz_support::format::*;
use crate::fuzz_support::reference::*;
use crate::oracle::{Function as F, State};
use combining_gear::fmi2::types::*;
use std::ptr::{null, null_mut};

use fmi2Status::{fmi2Error as ERROR, fmi2OK as OK};

impl Fuzzer<'_> {
    pub(crate) fn handle_of(&self, p: fmi2FMUstate) -> Option<usize> {
        self.handles.iter().position(|h| h.ptr == p)
    }

    /// Frees handle `k` through instance `i` (a checking call).
    pub(crate) fn release_handle(&mut self, k: usize, i: usize) {
        let mut h = self.handles.swap_remove(k);
        self.stats.check_calls += 1;
        // SAFETY: a live handle from this library, freed once.
        let s = unsafe { (self.api.free_fmu_state)(self.insts[i].c, &mut h.ptr) };
        if s != OK || !h.ptr.is_null() {
            self.fail("freeing a live FMU state failed");
        }
        self.insts[i].log.take();
    }

    pub(crate) fn fuzz_get_state(&mut self, i: usize) {
        let (mut slot, null_slot) = self.some_slot();
        if slot.is_null() && !null_slot && self.handles.len() >= self.config.max_handles {
            let k = self.below(self.handles.len() as u64) as usize;
            self.release_handle(k, i);
        }
        let old = slot;
        let want = if null_slot { ERROR } else { OK };
        let desc = format!(
            "({})",
            if null_slot {
                "NULL".into()
            } else if old.is_null() {
                "new".into()
            } else {
                format!("reuse {old:p}")
            }
        );
        let (s, before, after) =
            self.on_instance(i, F::GetFMUstate, desc, Expect::Is(want), |api, c| {
                // SAFETY: NULL, or a valid slot holding NULL or a live handle.
                unsafe { (api.get_fmu_state)(c, if null_slot { null_mut() } else { &mut slot }) }
            });
        if s == OK {
            if slot.is_null() || (!old.is_null() && slot != old) {
                self.fail("fmi2GetFMUstate did not return (or reuse) a handle");
            }
            let bytes = self.serialized(i, slot);
            if bytes != after.bytes {
                self.fail("the saved state is not the instance's state");
            }
            let saved = Saved {
                ptr: slot,
                model: self.insts[i].model,
                me: self.insts[i].me,
                f: self.insts[i].f,
                bytes,
                values: Some(before.values.clone()),
            };
            match self.handle_of(slot) {
                Some(k) => self.handles[k] = saved,
                None => self.handles.push(saved),
            }
        }
        self.finish(i, after);
    }

    /// The bytes of handle `p` (checking calls).
    pub(crate) fn serialized(&mut self, i: usize, p: fmi2FMUstate) -> Vec<u8> {
        let c = self.insts[i].c;
        let mut n = 0usize;
        self.stats.check_calls += 2;
        // SAFETY: live handle, valid out-pointer.
        let s1 = unsafe { (self.api.serialized_fmu_state_size)(c, p, &mut n) };
        let mut b = vec![0u8; n];
        // SAFETY: room for `n` bytes.
        let s2 = unsafe { (self.api.serialize_fmu_state)(c, p, b.as_mut_ptr().cast(), n) };
        if s1 != OK || s2 != OK {
            self.fail("serializing a live handle failed");
        }
        b
    }

    pub(crate) fn fuzz_set_state(&mut self, i: usize) {
        let m = self.insts[i].model;
        let k = (!self.handles.is_empty() && self.chance(94))
            .then(|| self.below(self.handles.len() as u64) as usize);
        let p = k.map_or(null_mut(), |k| self.handles[k].ptr);
        let me = self.insts[i].me;
        let same_model = k.is_some_and(|k| self.handles[k].model == m && self.handles[k].me == me);
        let want = if same_model { OK } else { ERROR };
        let desc = format!(
            "({})",
            k.map_or("NULL".into(), |k| format!(
                "{p:p} of model {}",
                self.handles[k].model
            ))
        );
        let (s, _, after) =
            self.on_instance(i, F::SetFMUstate, desc, Expect::Is(want), |api, c| {
                // SAFETY: NULL or a live handle.
                unsafe { (api.set_fmu_state)(c, p) }
            });
        if s == OK {
            let h = &self.handles[k.expect("a handle")];
            // The slave is in the state the FMU state was saved in, with its times
            // (`oracle::Next::Restored`).
            self.insts[i].f = h.f;
            // Restoring reproduces the saved state bit for bit (a forged one up to the
            // undefined stop time, which is written back as the canonical NaN).
            if after.bytes != canonical(&h.bytes) {
                self.fail("after fmi2SetFMUstate the instance's state is not the one saved");
            }
            if let Some(values) = &h.values {
                if *values != after.values {
                    self.fail(
                        "after fmi2SetFMUstate the variables are not those of the saved state",
                    );
                }
            }
        }
        self.finish(i, after);
    }

    pub(crate) fn fuzz_free_state(&mut self, i: usize) {
        let kind = self.below(100);
        let k = (kind >= 15 && !self.handles.is_empty())
            .then(|| self.below(self.handles.len() as u64) as usize);
        let null_slot = kind < 5;
        let mut slot = k.map_or(null_mut(), |k| self.handles[k].ptr);
        let want = if null_slot { ERROR } else { OK };
        let desc = format!(
            "({})",
            if null_slot {
                "NULL slot".into()
            } else {
                format!("{slot:p}")
            }
        );
        let (s, _, after) =
            self.on_instance(i, F::FreeFMUstate, desc, Expect::Is(want), |api, c| {
                // SAFETY: NULL, or a slot holding NULL or a live handle (freed once).
                unsafe { (api.free_fmu_state)(c, if null_slot { null_mut() } else { &mut slot }) }
            });
        if s == OK {
            if !slot.is_null() {
                self.fail("fmi2FreeFMUstate did not set the handle to NULL");
            }
            if let Some(k) = k {
                self.handles.swap_remove(k);
            }
        }
        self.finish(i, after);
    }

    pub(crate) fn fuzz_state_size(&mut self, i: usize) {
        let k = (!self.handles.is_empty() && self.chance(92))
            .then(|| self.below(self.handles.len() as u64) as usize);
        let p = k.map_or(null_mut(), |k| self.handles[k].ptr);
        let null_size = self.chance(6);
        let mut n = usize::MAX;
        let want = if k.is_some() && !null_size { OK } else { ERROR };
        let (s, _, after) = self.on_instance(
            i,
            F::SerializedFMUstateSize,
            format!("({p:p}, size={})", if null_size { "NULL" } else { "&n" }),
            Expect::Is(want),
            |api, c| {
                // SAFETY: NULL or a live handle; NULL or a valid out-pointer.
                unsafe {
                    (api.serialized_fmu_state_size)(
                        c,
                        p,
                        if null_size { null_mut() } else { &mut n },
                    )
                }
            },
        );
        if s == OK && n != self.handles[k.expect("handle")].bytes.len() {
            self.fail(format!("fmi2SerializedFMUstateSize says {n}"));
        } else if s != OK && n != usize::MAX {
            self.fail("the refused fmi2SerializedFMUstateSize wrote the size");
        }
        self.finish(i, after);
    }

    pub(crate) fn fuzz_serialize(&mut self, i: usize) {
        let k = (!self.handles.is_empty() && self.chance(92))
            .then(|| self.below(self.handles.len() as u64) as usize);
        let p = k.map_or(null_mut(), |k| self.handles[k].ptr);
        let len = k.map_or(0, |k| self.handles[k].bytes.len());
        let size = match self.below(100) {
            0..=59 => len,
            60..=74 => len + 1 + self.below(64) as usize,
            75..=89 => len.saturating_sub(1 + self.below(len.max(1) as u64) as usize),
            _ => 0,
        };
        let mut buf = vec![0xa5u8; size.max(len) + 16];
        let null_buf = self.chance(8);
        let want = if k.is_some() && size >= len && !null_buf {
            OK
        } else {
            ERROR
        };
        let bp = if null_buf {
            null_mut()
        } else {
            buf.as_mut_ptr()
        };
        let (s, _, after) = self.on_instance(
            i,
            F::SerializeFMUstate,
            format!(
                "({p:p}, size={size} of {len}{})",
                if null_buf { ", NULL buffer" } else { "" }
            ),
            Expect::Is(want),
            |api, c| {
                // SAFETY: NULL or a live handle; the buffer is NULL or has room for `size`.
                unsafe { (api.serialize_fmu_state)(c, p, bp.cast(), size) }
            },
        );
        if s == OK {
            let h = &self.handles[k.expect("handle")];
            if buf[..len] != h.bytes[..] || buf[len..].iter().any(|&b| b != 0xa5) {
                self.fail("fmi2SerializeFMUstate did not write exactly the state's bytes");
            }
        } else if buf.iter().any(|&b| b != 0xa5) {
            self.fail("the refused fmi2SerializeFMUstate wrote into the buffer");
        }
        self.finish(i, after);
    }

    /// `fmi2DeSerializeFMUstate` of a state chosen by [`Fuzzer::some_state_bytes`].
    pub(crate) fn fuzz_deserialize(&mut self, i: usize) {
        let m = self.insts[i].model;
        let me = self.insts[i].me;
        let (bytes, mut want, forged, what) = self.some_state_bytes(m, me);
        self.stats.states_tried += 1;
        if forged {
            self.stats.forged_tried += 1;
        }
        let null_bytes = !bytes.is_empty() && self.chance(3);
        let zero = self.chance(2);
        let (mut slot, null_slot) = self.some_slot();
        if slot.is_null() && !null_slot && self.handles.len() >= self.config.max_handles {
            let k = self.below(self.handles.len() as u64) as usize;
            self.release_handle(k, i);
        }
        let old = slot;
        let old_bytes = self.handle_of(old).map(|k| self.handles[k].bytes.clone());
        let size = if zero { 0 } else { bytes.len() };
        if null_bytes || null_slot || zero {
            want = Expect::Is(ERROR);
        }
        let desc = format!(
            "({what}, {} bytes{}{}{})",
            bytes.len(),
            if null_bytes { ", NULL data" } else { "" },
            if zero { ", size 0" } else { "" },
            if null_slot {
                ", NULL slot"
            } else if old.is_null() {
                ""
            } else {
                ", reuse handle"
            }
        );
        let data = if null_bytes { null() } else { bytes.as_ptr() };
        let (s, _, after) = self.on_instance(i, F::DeSerializeFMUstate, desc, want, |api, c| {
            // SAFETY: `data` is NULL or holds `size` bytes; the slot is NULL or valid and
            // holds NULL or a live handle.
            unsafe {
                (api.de_serialize_fmu_state)(
                    c,
                    data.cast(),
                    size,
                    if null_slot { null_mut() } else { &mut slot },
                )
            }
        });
        if s == OK {
            if slot.is_null() || (!old.is_null() && slot != old) {
                self.fail("fmi2DeSerializeFMUstate did not return (or reuse) a handle");
            }
            if forged {
                self.stats.forged_accepted += 1;
            }
            if self.serialized(i, slot) != bytes {
                self.fail("the deserialized handle does not hold the bytes given");
            }
            let Some(f) = Fields::of_bytes(&bytes) else {
                self.fail("accepted a state whose instance fields are not valid");
            };
            // A state some live handle holds has that handle's values.
            let values = self
                .handles
                .iter()
                .find(|h| h.bytes == bytes)
                .and_then(|h| h.values.clone());
            let saved = Saved {
                ptr: slot,
                model: m,
                me,
                f,
                bytes,
                values,
            };
            match self.handle_of(slot) {
                Some(k) => self.handles[k] = saved,
                None => self.handles.push(saved),
            }
        } else if !null_slot {
            if slot != old {
                self.fail("the refused fmi2DeSerializeFMUstate changed the handle pointer");
            }
            if let Some(ob) = old_bytes {
                if self.serialized(i, old) != ob {
                    self.fail("the refused fmi2DeSerializeFMUstate changed the handle's state");
                }
            }
        }
        self.finish(i, after);
    }

    /// One input of the coverage-guided deserialize target: an instance of a model in a
    /// state, then `fmi2DeSerializeFMUstate` of the input's bytes — raw, or laid over a
    /// valid state (XOR) with the checksum recomputed so the payload decoder is reached —
    /// and, when accepted, `fmi2SetFMUstate`, reads and a short step.
    pub fn deserialize_case(&mut self, data: &[u8]) {
        self.stats.inputs += 1;
        let (head, rest) = data.split_at(data.len().min(2));
        let h0 = head.first().copied().unwrap_or(0);
        let h1 = head.get(1).copied().unwrap_or(0);
        let m = usize::from(h0 & 1);
        let i = self.new_valid_instance(m, "deserialize target");
        // The state to restore into: as chosen, through legal calls.
        self.reach(i, (h0 >> 1) % 4);
        let mut base = {
            let s = self.snapshot(i);
            s.bytes
        };
        let (bytes, forged, what) = match (h0 >> 3) % 4 {
            0 => (rest.to_vec(), false, "raw input".to_owned()),
            1 | 2 => {
                // Overlay at an offset: XOR the input into the valid state.
                let at = usize::from(h1) * base.len() / 256;
                for (k, &b) in rest.iter().enumerate() {
                    if let Some(x) = base.get_mut(HEADER_LEN.max(at) + k) {
                        *x ^= b;
                    }
                }
                if base.len() > HEADER_LEN + 8 {
                    reseal(&mut base);
                }
                (base, true, format!("xor at {at}, resealed"))
            }
            _ => {
                // The input as the payload of a valid envelope.
                let mut b = base[..HEADER_LEN].to_vec();
                b.extend_from_slice(rest);
                let len = rest.len() as u64;
                b[16..24].copy_from_slice(&len.to_le_bytes());
                b.extend_from_slice(&[0; 8]);
                reseal(&mut b);
                (b, true, "payload from the input".to_owned())
            }
        };
        self.fuzz_deserialize_exact(i, bytes, forged, what);
        self.drop_all();
    }

    pub(crate) fn fuzz_deserialize_exact(
        &mut self,
        i: usize,
        bytes: Vec<u8>,
        forged: bool,
        what: String,
    ) {
        self.stats.states_tried += 1;
        if forged {
            self.stats.forged_tried += 1;
        }
        let mut slot: fmi2FMUstate = null_mut();
        let (s, _, after) = self.on_instance(
            i,
            F::DeSerializeFMUstate,
            format!("({what}, {} bytes)", bytes.len()),
            Expect::OkOrError,
            |api, c| {
                // SAFETY: `bytes` holds `len` bytes; the slot holds NULL.
                unsafe {
                    (api.de_serialize_fmu_state)(c, bytes.as_ptr().cast(), bytes.len(), &mut slot)
                }
            },
        );
        self.finish(i, after);
        if s != OK {
            if !slot.is_null() {
                self.fail("a refused fmi2DeSerializeFMUstate returned a handle");
            }
            return;
        }
        if forged {
            self.stats.forged_accepted += 1;
        }
        let Some(f) = Fields::of_bytes(&bytes) else {
            self.fail("accepted a state whose instance fields are not valid");
        };
        let m = self.insts[i].model;
        self.handles.push(Saved {
            ptr: slot,
            model: m,
            me: self.insts[i].me,
            f,
            bytes,
            values: None,
        });
        let k = self.handles.len() - 1;
        // Restore it (must succeed: it was decoded completely), check, and take a step.
        let p = self.handles[k].ptr;
        let (_, _, after) = self.on_instance(
            i,
            F::SetFMUstate,
            "(accepted state)".into(),
            Expect::Is(OK),
            |api, c| {
                // SAFETY: a live handle.
                unsafe { (api.set_fmu_state)(c, p) }
            },
        );
        self.insts[i].f = self.handles[k].f;
        if after.bytes != canonical(&self.handles[k].bytes) {
            self.fail("after fmi2SetFMUstate the instance's state is not the one deserialized");
        }
        self.finish(i, after);
        if self.insts[i].f.st == State::StepComplete {
            self.fuzz_step(i);
        }
    }
}
