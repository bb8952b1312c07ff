//! The custom forcing of [`super::Sim::step`], evaluated at every stage of MuJoCo's integrator: a
//! per-thread table of the forcings of the steps running, by the `mjData` they step, and the
//! passive-force callback that dispatches through it (a callback per model, not a global state).
use std::cell::RefCell;
use std::panic::{catch_unwind, AssertUnwindSafe};

use mujoco_rs::mujoco_c::{self, mjData, mjModel};

/// The custom forces of one [`Sim::step`](super::Sim::step): `(time, qpos, qvel, out)`.
pub(super) type Forcing<'a> = dyn FnMut(f64, &[f64], &[f64], &mut [f64]) + 'a;

thread_local! {
    /// The forcings of the steps running on this thread, by the `mjData` they step: the
    /// passive-force callback dispatches through the pointer MuJoCo hands it. A step runs on
    /// one thread and MuJoCo calls the callback on the thread of `mj_step` (our models are far
    /// too small for its thread pool), so a per-thread table is the whole registry; nested
    /// steps of different instances (none today) would simply have two entries.
    static FORCINGS: RefCell<Vec<(usize, *mut Forcing<'static>)>> = const { RefCell::new(Vec::new()) };
    /// A forcing panicked inside the callback (it cannot unwind through MuJoCo's C frames).
    pub(super) static FORCE_PANICKED: std::cell::Cell<bool> = const { std::cell::Cell::new(false) };
}

/// A forcing registered for the `mjData` `d` while it lives (removed when dropped, also while
/// unwinding from an `mju_error`).
pub(super) struct Registered(usize);

impl Registered {
    /// # Safety
    /// `f` must outlive the returned value (it is removed from the table when that is dropped).
    pub(super) unsafe fn new(d: *mut mjData, f: &mut Forcing<'_>) -> Registered {
        // SAFETY: the lifetime is erased only for the table; the entry is removed before `f`
        // goes out of scope (the caller drops the `Registered` first).
        let f: *mut Forcing<'static> = unsafe { std::mem::transmute::<*mut Forcing<'_>, *mut Forcing<'static>>(f) };
        install_passive_callback();
        FORCINGS.with(|t| t.borrow_mut().push((d as usize, f)));
        Registered(d as usize)
    }
}

impl Drop for Registered {
    fn drop(&mut self) {
        FORCINGS.with(|t| {
            let mut t = t.borrow_mut();
            if let Some(i) = t.iter().rposition(|e| e.0 == self.0) {
                t.swap_remove(i);
            }
        });
    }
}

/// Makes [`passive_callback`] MuJoCo's passive-force hook. Done before every RK4 step, not
/// once: the hook is one pointer of the process's `libmujoco`, which other code of the process
/// may share (Python's `mujoco` package loads the same library and sets the hook from
/// `mujoco.set_mjcb_passive`); ours is put back before each of our steps. It does nothing for
/// a model it has no forcing registered for, so another user's models see no forces from it
/// — but while a step of ours runs, a callback set by other code is not called for theirs.
fn install_passive_callback() {
    type Generic = Option<unsafe extern "C" fn(*const mjModel, *mut mjData)>;
    let ours: Generic = Some(passive_callback);
    // SAFETY: the hook is a pointer-sized global; it is read and written atomically here
    // (other threads of ours store the same value).
    unsafe {
        let slot = &*(std::ptr::addr_of_mut!(mujoco_c::mjcb_passive) as *const std::sync::atomic::AtomicUsize);
        let want = std::mem::transmute::<Generic, usize>(ours);
        if slot.load(std::sync::atomic::Ordering::Relaxed) != want {
            slot.store(want, std::sync::atomic::Ordering::Relaxed);
        }
    }
}

/// `mjcb_passive`: MuJoCo calls it at the end of `mj_passive`, inside every evaluation of the
/// dynamics (each RK4 stage), with that evaluation's state and time. Adds the forcing
/// registered for this `mjData` to `qfrc_passive` (nothing if none is: another model of the
/// process). A panicking forcing (none of ours can) writes NaN, which MuJoCo's acceleration
/// check reports as a warning, and flags the step as failed.
unsafe extern "C" fn passive_callback(m: *const mjModel, d: *mut mjData) {
    let Some(f) = FORCINGS.with(|t| t.borrow().iter().rev().find(|e| e.0 == d as usize).map(|e| e.1)) else {
        return;
    };
    // SAFETY: MuJoCo passes its model and data; the arrays have nq/nv entries; `f` is alive
    // (registered by the step running on this thread).
    unsafe {
        let (nq, nv) = ((*m).nq as usize, (*m).nv as usize);
        let mut buf = [0.0f64; MAX_NV];
        let out = &mut buf[..nv.min(MAX_NV)];
        let q = std::slice::from_raw_parts((*d).qpos, nq);
        let v = std::slice::from_raw_parts((*d).qvel, nv);
        let time = (*d).time;
        let ok = catch_unwind(AssertUnwindSafe(|| (*f)(time, q, v, out))).is_ok();
        let passive = std::slice::from_raw_parts_mut((*d).qfrc_passive, nv);
        if ok && nv <= MAX_NV {
            for (p, x) in passive.iter_mut().zip(out.iter()) {
                *p += *x;
            }
        } else {
            FORCE_PANICKED.with(|p| p.set(true));
            passive.fill(f64::NAN);
        }
    }
}

/// Most degrees of freedom a plant with custom forcing may have (the stage has 6).
pub const MAX_NV: usize = 32;
