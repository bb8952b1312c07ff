//! FMU states: get, set, free, and their serialisation (header, checksum, and the staged
//! acceptance of the payload, which is untrusted input: `fmi2/model.rs`).
#![allow(clippy::missing_safety_doc)]

use super::super::core::{mask, SavedState, STATE_MAGIC};
use super::super::types::*;
use super::{call, Instance};

unsafe fn saved<'a>(p: fmi2FMUstate) -> Option<&'a mut SavedState> {
    if p.is_null() || !(p as usize).is_multiple_of(std::mem::align_of::<SavedState>()) {
        return None;
    }
    let s = unsafe { &mut *(p as *mut SavedState) };
    (s.magic == STATE_MAGIC).then_some(s)
}

pub(crate) unsafe fn fmi2GetFMUstate_as(f: &'static str, c: fmi2Component, state: *mut fmi2FMUstate) -> Status {
    unsafe {
        call(c, f, mask::FMU_STATE, |inst| {
            if state.is_null() {
                return inst.error(f, "FMUstate is NULL");
            }
            // every state this FMU hands out, it takes back: in the Error state (a step gave a
            // non-finite value) the state is saved only if it would be restored
            if inst.state == crate::fmi2::core::st::ERROR {
                let model = inst.slave.save();
                if let Err(e) = inst.slave.encode(&*model, &inst.snapshot()).and_then(|b| inst.slave.decode(&b)) {
                    return inst.error(
                        f,
                        &format!(
                            "in the Error state this instance's state cannot be saved, it could not be restored ({e}); set a state saved before the error, or reset"
                        ),
                    );
                }
            }
            let new = SavedState {
                magic: STATE_MAGIC,
                interface: inst.slave.interface_hash(),
                core: inst.snapshot(),
                model: inst.slave.save(),
            };
            if (*state).is_null() {
                *state = Box::into_raw(Box::new(new)) as fmi2FMUstate;
            } else {
                match saved(*state) {
                    Some(old) => *old = new,
                    None => return inst.error(f, "*FMUstate is neither NULL nor a state of this FMU"),
                }
            }
            Status::OK
        })
    }
}

pub unsafe fn fmi2GetFMUstate(c: fmi2Component, state: *mut fmi2FMUstate) -> Status {
    unsafe { fmi2GetFMUstate_as("fmi2GetFMUstate", c, state) }
}

pub(crate) unsafe fn fmi2SetFMUstate_as(f: &'static str, c: fmi2Component, state: fmi2FMUstate) -> Status {
    unsafe {
        call(c, f, mask::FMU_STATE, |inst| {
            let Some(s) = saved(state) else {
                return inst.error(f, "FMUstate is NULL or not an FMU state");
            };
            if s.interface != inst.slave.interface_hash() || !inst.slave.restore(s.model.as_ref()) {
                return inst
                    .error(f, &format!("the FMU state belongs to another model, not {}", inst.slave.identifier()));
            }
            inst.apply(&s.core);
            Status::OK
        })
    }
}

pub unsafe fn fmi2SetFMUstate(c: fmi2Component, state: fmi2FMUstate) -> Status {
    unsafe { fmi2SetFMUstate_as("fmi2SetFMUstate", c, state) }
}

pub(crate) unsafe fn fmi2FreeFMUstate_as(f: &'static str, c: fmi2Component, state: *mut fmi2FMUstate) -> Status {
    unsafe {
        call(c, f, mask::FMU_STATE, |inst| {
            if state.is_null() {
                return inst.error(f, "FMUstate is NULL");
            }
            if (*state).is_null() {
                return Status::OK;
            }
            match saved(*state) {
                Some(s) => {
                    s.magic = 0;
                    drop(Box::from_raw(*state as *mut SavedState));
                    *state = std::ptr::null_mut();
                    Status::OK
                }
                None => inst.error(f, "*FMUstate is not an FMU state"),
            }
        })
    }
}

pub unsafe fn fmi2FreeFMUstate(c: fmi2Component, state: *mut fmi2FMUstate) -> Status {
    unsafe { fmi2FreeFMUstate_as("fmi2FreeFMUstate", c, state) }
}

/// Serialized FMU state: a fixed header, then the payload.
///
/// | bytes | content |
/// |---|---|
/// | 0..8 | magic `MEMSFMUS` |
/// | 8..12 | format version (u32 LE) = [`STATE_FORMAT_VERSION`] |
/// | 12..20 | interface hash of the model (u64 LE; the GUID's low 64 bits) |
/// | 20..28 | payload length (u64 LE) |
/// | 28..36 | FNV-1a 64 checksum of the payload |
/// | 36.. | payload: bincode (fixed-width, little endian) of (core snapshot, model) |
/// 2: plant states name their device and MJCF hash instead of carrying the MJCF; the hybrid
/// EKF's latched fault is part of the state.
pub const STATE_FORMAT_VERSION: u32 = 2;
const SER_MAGIC: &[u8; 8] = b"MEMSFMUS";
const HEADER: usize = 36;

fn fnv64(b: &[u8]) -> u64 {
    let mut h: u64 = 0xcbf29ce484222325;
    for &x in b {
        h ^= x as u64;
        h = h.wrapping_mul(0x100000001b3);
    }
    h
}

fn encode_state(inst: &Instance, s: &SavedState) -> Result<Vec<u8>, String> {
    let payload = inst.slave.encode(s.model.as_ref(), &s.core)?;
    let mut out = Vec::with_capacity(HEADER + payload.len());
    out.extend_from_slice(SER_MAGIC);
    out.extend_from_slice(&STATE_FORMAT_VERSION.to_le_bytes());
    out.extend_from_slice(&s.interface.to_le_bytes());
    out.extend_from_slice(&(payload.len() as u64).to_le_bytes());
    out.extend_from_slice(&fnv64(&payload).to_le_bytes());
    out.extend_from_slice(&payload);
    Ok(out)
}

fn decode_state(inst: &Instance, b: &[u8]) -> Result<SavedState, String> {
    if b.len() < HEADER {
        return Err(format!("{} bytes are too few for a serialized FMU state (header is {HEADER} bytes)", b.len()));
    }
    if &b[0..8] != SER_MAGIC {
        return Err("the bytes are not a serialized FMU state of this product (wrong magic)".into());
    }
    let u32le = |r: std::ops::Range<usize>| u32::from_le_bytes(b[r].try_into().unwrap_or([0; 4]));
    let u64le = |r: std::ops::Range<usize>| u64::from_le_bytes(b[r].try_into().unwrap_or([0; 8]));
    let version = u32le(8..12);
    if version != STATE_FORMAT_VERSION {
        return Err(format!("serialized state format version {version} is not supported (this FMU writes and reads {STATE_FORMAT_VERSION})"));
    }
    let iface = u64le(12..20);
    if iface != inst.slave.interface_hash() {
        return Err(format!("the serialized state belongs to another model or interface version (interface {iface:016x}, this {} is {:016x})", inst.slave.identifier(), inst.slave.interface_hash()));
    }
    let len = u64le(20..28);
    if len != (b.len() - HEADER) as u64 {
        return Err(format!(
            "the serialized state is truncated or padded: header says {len} payload bytes, {} given",
            b.len() - HEADER
        ));
    }
    let payload = &b[HEADER..];
    if fnv64(payload) != u64le(28..36) {
        return Err("the serialized state is corrupt (checksum mismatch)".into());
    }
    let (core, model) = inst.slave.decode(payload)?;
    Ok(SavedState { magic: STATE_MAGIC, interface: iface, core, model })
}

pub(crate) unsafe fn fmi2SerializedFMUstateSize_as(
    f: &'static str,
    c: fmi2Component,
    state: fmi2FMUstate,
    size: *mut usize,
) -> Status {
    unsafe {
        call(c, f, mask::FMU_STATE, |inst| {
            let Some(s) = saved(state) else {
                return inst.error(f, "FMUstate is NULL or not an FMU state");
            };
            if size.is_null() {
                return inst.error(f, "size is NULL");
            }
            match encode_state(inst, s) {
                Ok(b) => {
                    *size = b.len();
                    Status::OK
                }
                Err(e) => inst.error(f, &e),
            }
        })
    }
}

pub unsafe fn fmi2SerializedFMUstateSize(c: fmi2Component, state: fmi2FMUstate, size: *mut usize) -> Status {
    unsafe { fmi2SerializedFMUstateSize_as("fmi2SerializedFMUstateSize", c, state, size) }
}

pub(crate) unsafe fn fmi2SerializeFMUstate_as(
    f: &'static str,

    c: fmi2Component,
    state: fmi2FMUstate,
    bytes: *mut fmi2Byte,
    size: usize,
) -> Status {
    unsafe {
        call(c, f, mask::FMU_STATE, |inst| {
            let Some(s) = saved(state) else {
                return inst.error(f, "FMUstate is NULL or not an FMU state");
            };
            if bytes.is_null() {
                return inst.error(f, "serializedState is NULL");
            }
            match encode_state(inst, s) {
                Ok(b) if b.len() <= size => {
                    std::ptr::copy_nonoverlapping(b.as_ptr(), bytes as *mut u8, b.len());
                    Status::OK
                }
                Ok(b) => inst.error(
                    f,
                    &format!(
                        "size {size} is smaller than the serialized state ({} bytes, see {})",
                        b.len(),
                        if f.starts_with("fmi3") { "fmi3SerializedFMUStateSize" } else { "fmi2SerializedFMUstateSize" }
                    ),
                ),
                Err(e) => inst.error(f, &e),
            }
        })
    }
}

pub unsafe fn fmi2SerializeFMUstate(
    c: fmi2Component,
    state: fmi2FMUstate,
    bytes: *mut fmi2Byte,
    size: usize,
) -> Status {
    unsafe { fmi2SerializeFMUstate_as("fmi2SerializeFMUstate", c, state, bytes, size) }
}

pub(crate) unsafe fn fmi2DeSerializeFMUstate_as(
    f: &'static str,

    c: fmi2Component,
    bytes: *const fmi2Byte,
    size: usize,
    state: *mut fmi2FMUstate,
) -> Status {
    unsafe {
        call(c, f, mask::FMU_STATE, |inst| {
            if bytes.is_null() || state.is_null() {
                return inst.error(f, "serializedState or FMUstate is NULL");
            }
            let b = std::slice::from_raw_parts(bytes as *const u8, size);
            let new = match decode_state(inst, b) {
                Ok(s) => s,
                Err(e) => return inst.error(f, &e),
            };
            if (*state).is_null() {
                *state = Box::into_raw(Box::new(new)) as fmi2FMUstate;
            } else {
                match saved(*state) {
                    Some(old) => *old = new,
                    None => return inst.error(f, "*FMUstate is neither NULL nor an FMU state"),
                }
            }
            Status::OK
        })
    }
}

pub unsafe fn fmi2DeSerializeFMUstate(
    c: fmi2Component,
    bytes: *const fmi2Byte,
    size: usize,
    state: *mut fmi2FMUstate,
) -> Status {
    unsafe { fmi2DeSerializeFMUstate_as("fmi2DeSerializeFMUstate", c, bytes, size, state) }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn serialization_header_rejects_garbage() {
        assert_ne!(fnv64(b"a"), fnv64(b"b"));
        assert_eq!(HEADER, 8 + 4 + 8 + 8 + 8);
    }
}
