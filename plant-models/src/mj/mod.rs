//! The MuJoCo glue every plant uses: error and warning handlers, loading an MJCF device folder
//! with MuJoCo's own error messages, one integration step with custom forcing written between
//! `mj_step1` and `mj_step2`, the integration state for saving and restoring, and reading the
//! device constants from `<custom><numeric>`.
//!
//! Nothing here knows about FMI.
//!
//! **Errors.** MuJoCo's default error handler prints and calls `exit()`; the default warning
//! handler prints to stdout and appends to `MUJOCO_LOG.TXT` in the working directory. Both are
//! wrong inside a host process, so [`install_handlers`] sets the legacy `mju_user_error` /
//! `mju_user_warning` hooks once per process, before any model is loaded. The error hook must
//! not return into MuJoCo (the engine would continue in a broken state): it unwinds (Rust
//! `resume_unwind` through the `C-unwind` ABI) to the [`guard`] around the MuJoCo call, which
//! turns it into an `Err` with MuJoCo's message. Warnings are collected per thread and reported
//! by the call that raised them. Outside a guard (other code of the process using MuJoCo
//! without its own handler) the hooks behave like MuJoCo's defaults: print to stderr, and end
//! the process on an error (never unwind through frames that are not ours). Model loading reports parse and compile errors through
//! `mj_loadXML`'s error buffer (MuJoCo's compiler catches them itself), so a broken MJCF is an
//! `Err` with MuJoCo's text whatever hook is installed. Python's `mujoco` package installs
//! thread-local handlers only around its own calls, so both can share one `libmujoco` in a
//! process.
use std::cell::RefCell;
use std::ffi::{c_char, CStr};
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::{Path, PathBuf};
use std::sync::{Arc, Once};

use mujoco_rs::mujoco_c::{self, mjData, mjModel, mjtObj};

mod passive;
use mujoco_rs::wrappers::mj_data::MjData;
use mujoco_rs::wrappers::mj_model::MjModel;
pub use passive::MAX_NV;
use passive::{Registered, FORCE_PANICKED};
use serde::{Deserialize, Serialize};

/// `mjSTATE_INTEGRATION`: everything `mj_step` reads (time, qpos, qvel, act, history,
/// warm-start, ctrl, applied forces, mocap, user data, plugin state): restoring it reproduces
/// the continuation bit for bit.
pub const STATE_INTEGRATION: u32 = mujoco_c::mjtState::mjSTATE_INTEGRATION as u32;

/// The message of an `mju_error` raised inside a guarded MuJoCo call (the unwind payload).
#[derive(Debug)]
struct MujocoError(String);

thread_local! {
    static WARNINGS: RefCell<Vec<String>> = const { RefCell::new(Vec::new()) };
    /// Depth of [`guard`] calls on this thread: only inside one may the error hook unwind.
    static GUARDED: std::cell::Cell<u32> = const { std::cell::Cell::new(0) };
}

fn text(msg: *const c_char) -> String {
    if msg.is_null() {
        "(no message)".to_owned()
    } else {
        // SAFETY: MuJoCo passes a NUL-terminated buffer that lives for the call.
        unsafe { CStr::from_ptr(msg) }.to_string_lossy().trim().to_owned()
    }
}

/// `mju_user_error`: never returns into MuJoCo. Inside a [`guard`] it unwinds to it; anywhere
/// else (MuJoCo used by other code of the process, outside our calls) it does what MuJoCo's
/// default handler does: print and end the process, rather than unwind through foreign frames.
unsafe extern "C-unwind" fn on_error(msg: *const c_char) {
    let m = text(msg);
    if GUARDED.with(|g| g.get()) > 0 {
        std::panic::resume_unwind(Box::new(MujocoError(m)))
    }
    eprintln!("ERROR: {m}");
    std::process::exit(1)
}

/// `mju_user_warning`: inside a [`guard`], keep the message for the caller (per thread) and
/// print nothing; elsewhere print it to stderr as MuJoCo's default handler does.
unsafe extern "C-unwind" fn on_warning(msg: *const c_char) {
    let m = text(msg);
    if GUARDED.with(|g| g.get()) == 0 {
        eprintln!("WARNING: {m}");
        return;
    }
    WARNINGS.with(|w| {
        let mut w = w.borrow_mut();
        if w.len() < 64 {
            w.push(m);
        }
    });
}

static HANDLERS: Once = Once::new();

/// Installs the error and warning hooks (once per process). Called by every loader before it
/// touches MuJoCo, so no model can be loaded without them.
pub fn install_handlers() {
    HANDLERS.call_once(|| {
        type Legacy = Option<unsafe extern "C" fn(*const c_char)>;
        // SAFETY: "C-unwind" and "C" function pointers have the same calling convention; the
        // "-unwind" ABI is what makes unwinding out of `on_error` defined. The two globals
        // are written once, before this process loads any model through this crate.
        unsafe {
            mujoco_c::mju_user_error =
                std::mem::transmute::<unsafe extern "C-unwind" fn(*const c_char), Legacy>(on_error);
            mujoco_c::mju_user_warning =
                std::mem::transmute::<unsafe extern "C-unwind" fn(*const c_char), Legacy>(on_warning);
        }
    });
}

fn take_warnings() -> Vec<String> {
    WARNINGS.with(|w| std::mem::take(&mut *w.borrow_mut()))
}

/// The MuJoCo entry points this crate calls while stepping, declared with the `C-unwind` ABI
/// so that an `mju_error` raised inside them may unwind to [`guard`].
#[allow(clashing_extern_declarations)]
mod unwinding {
    use super::{mjData, mjModel};
    extern "C-unwind" {
        pub fn mj_step1(m: *const mjModel, d: *mut mjData);
        pub fn mj_step2(m: *const mjModel, d: *mut mjData);
        pub fn mj_step(m: *const mjModel, d: *mut mjData);
        pub fn mj_forward(m: *const mjModel, d: *mut mjData);
        pub fn mj_setConst(m: *mut mjModel, d: *mut mjData);
        pub fn mj_kinematics(m: *const mjModel, d: *mut mjData);
        pub fn mj_comPos(m: *const mjModel, d: *mut mjData);
        pub fn mj_comVel(m: *const mjModel, d: *mut mjData);
        pub fn mj_crb(m: *const mjModel, d: *mut mjData);
        pub fn mj_factorM(m: *const mjModel, d: *mut mjData);
        pub fn mj_passive(m: *const mjModel, d: *mut mjData);
        pub fn mj_rne(m: *const mjModel, d: *mut mjData, flg_acc: std::ffi::c_int, result: *mut f64);
    }
}

/// Runs MuJoCo code; an `mju_error` inside it becomes `Err(MuJoCo's message)`, a warning
/// raised during it becomes `Err` too (our devices never warn; a warning means the state is
/// not trustworthy, e.g. a bad number in qacc).
pub fn guard<R>(what: &str, f: impl FnOnce() -> R) -> Result<R, String> {
    install_handlers();
    take_warnings();
    GUARDED.with(|g| g.set(g.get() + 1));
    let r = catch_unwind(AssertUnwindSafe(f));
    GUARDED.with(|g| g.set(g.get() - 1));
    match r {
        Ok(r) => {
            let w = take_warnings();
            if w.is_empty() {
                Ok(r)
            } else {
                Err(format!("MuJoCo warning during {what}: {}", w.join("; ")))
            }
        }
        Err(payload) => match payload.downcast::<MujocoError>() {
            Ok(e) => Err(format!("MuJoCo error during {what}: {}", e.0)),
            Err(other) => std::panic::resume_unwind(other),
        },
    }
}

/// FNV-1a 64 of the `*.xml` files of a device folder (names and texts, in name order): the
/// identity of the MJCF a simulation was loaded from, which a saved state must match.
fn folder_hash(dir: &Path) -> Result<u64, String> {
    let entries = std::fs::read_dir(dir).map_err(|e| format!("cannot read {}: {e}", dir.display()))?;
    let mut names: Vec<PathBuf> = entries.filter_map(|e| e.ok().map(|e| e.path())).collect();
    names.sort();
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    let mut eat = |b: &[u8]| {
        for &x in (b.len() as u64).to_le_bytes().iter().chain(b) {
            h ^= x as u64;
            h = h.wrapping_mul(0x0100_0000_01b3);
        }
    };
    for p in names {
        if p.extension().is_some_and(|x| x == "xml") && p.is_file() {
            let name = p.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
            let text = std::fs::read(&p).map_err(|e| format!("cannot read {}: {e}", p.display()))?;
            eat(name.as_bytes());
            eat(&text);
        }
    }
    Ok(h)
}

/// A MuJoCo model and its data, owned together, with the identity of the device folder they
/// were loaded from.
///
/// `Clone` copies model and data exactly (`mj_copyModel`, `mj_copyData`). A saved state
/// ([`SimState`]) holds only the device's name and MJCF hash, the timestep and MuJoCo's
/// integration state; it is restored into a simulation loaded from the device folder itself
/// ([`Sim::restore`]), never by compiling text out of the state. Either way the copy continues
/// bit for bit like the original.
pub struct Sim {
    data: MjData<Box<MjModel>>,
    /// The device folder's name and the hash of its MJCF files as loaded.
    device: Arc<str>,
    mjcf_hash: u64,
    /// The nominal substep (the model's `opt.timestep`).
    timestep: f64,
}

impl Clone for Sim {
    fn clone(&self) -> Self {
        Sim { data: self.data.clone(), device: self.device.clone(), mjcf_hash: self.mjcf_hash, timestep: self.timestep }
    }
}

impl std::fmt::Debug for Sim {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Sim")
            .field("device", &self.device)
            .field("timestep", &self.timestep)
            .field("time", &self.time())
            .finish()
    }
}

/// What an FMU state holds of a simulation (see [`Sim`]).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SimState {
    /// Device folder name and FNV-1a hash of its MJCF files.
    pub device: String,
    pub mjcf_hash: u64,
    /// Nominal substep \[s\].
    pub timestep: f64,
    /// `mjSTATE_INTEGRATION` (time first).
    pub state: Vec<f64>,
}

impl Sim {
    /// Loads `<dir>/scene.xml` (MuJoCo reads the files, so a missing or broken MJCF gives
    /// MuJoCo's message) and keeps the folder's XML texts. `timestep`: `None` keeps the MJCF's
    /// `<option timestep>`.
    pub fn load(dir: &Path, timestep: Option<f64>) -> Result<Sim, String> {
        install_handlers();
        let scene = dir.join("scene.xml");
        let model = MjModel::from_xml(&scene).map_err(|e| format!("MuJoCo could not load {}: {e}", scene.display()))?;
        let device: Arc<str> = dir.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default().into();
        Sim::from_model(model, device, folder_hash(dir)?, timestep)
    }

    fn from_model(mut model: MjModel, device: Arc<str>, mjcf_hash: u64, timestep: Option<f64>) -> Result<Sim, String> {
        if let Some(dt) = timestep {
            if !(dt > 0.0 && dt.is_finite()) {
                return Err(format!("timestep {dt:e} s must be positive"));
            }
            // SAFETY: the timestep is a plain option value MuJoCo reads at every step.
            unsafe { model.ffi_mut() }.opt.timestep = dt;
        }
        let timestep = model.ffi().opt.timestep;
        let data = guard("mj_makeData", || MjData::try_new(Box::new(model)))?.map_err(|e| format!("MuJoCo: {e}"))?;
        let mut sim = Sim { data, device, mjcf_hash, timestep };
        sim.forward()?;
        Ok(sim)
    }

    pub fn model(&self) -> &mjModel {
        self.data.model().ffi()
    }

    pub fn data(&self) -> &mjData {
        self.data.ffi()
    }

    /// Raw pointers to the model (derived from a mutable borrow: the step writes the model's
    /// timestep) and the data, for MuJoCo calls.
    fn raw(&mut self) -> (*mut mjModel, *mut mjData) {
        // SAFETY: only the timestep (and, at load, a fabricated device's inertia constants, by
        // mj_setConst) are written through the model pointer; sizes and tables stay as they are. Both pointers are only handed to MuJoCo functions that
        // expect this model and this data.
        let m: *mut mjModel = unsafe { self.data.model_mut().ffi_mut() };
        let d: *mut mjData = unsafe { self.data.ffi_mut() };
        (m, d)
    }

    pub fn timestep(&self) -> f64 {
        self.timestep
    }

    pub fn time(&self) -> f64 {
        self.data().time
    }

    /// The integrator of the model: `true` for MuJoCo's semi-implicit Euler (the custom forces
    /// are written between `mj_step1` and `mj_step2`), `false` for RK4 and the implicit ones
    /// (the custom forces are added by the passive-force callback at every evaluation).
    pub fn is_euler(&self) -> bool {
        self.model().opt.integrator == mujoco_c::mjtIntegrator::mjINT_EULER as i32
    }

    /// One step of length `dt` (the nominal substep, or a shorter last one) with the custom
    /// generalized forces `force(s, qpos, qvel, out)`: `s` the time since the start of this
    /// step, `qpos`/`qvel` the state at which MuJoCo evaluates the dynamics, `out` (nv numbers,
    /// zeroed before the call) the forces.
    ///
    /// - Euler (the MJCF's `integrator="Euler"`): `mj_step1` (positions, velocities, sensors at
    ///   the current state), the forces into `qfrc_applied` (at `s = 0`), `mj_step2`
    ///   (actuation, acceleration, semi-implicit Euler with implicit damping): the forces are
    ///   held over the step and evaluated at the same state as MuJoCo's own spring and damper.
    /// - any other integrator (RK4): `mj_step`, with the forces added to `qfrc_passive` by the
    ///   passive-force callback (`passive::passive_callback`) at each of the integrator's evaluations,
    ///   at that evaluation's state and time: the forcing is as exact within the step as
    ///   MuJoCo's own forces. The callback finds this step's forces through the `mjData`
    ///   pointer it is called with (\[`FORCINGS`\]), never through a global "current instance".
    ///
    /// Either way `sensordata` holds the sensors of the state at the step's start afterwards.
    pub fn step(&mut self, dt: f64, mut force: impl FnMut(f64, &[f64], &[f64], &mut [f64])) -> Result<(), String> {
        let euler = self.is_euler();
        let (m, d) = self.raw();
        let nominal = self.timestep;
        let r = guard("mj_step", || {
            // SAFETY: m and d are this simulation's model and data; the timestep is restored
            // before the closure returns (also if MuJoCo unwinds: `Restore` is dropped then).
            unsafe {
                (*m).opt.timestep = dt;
                let restore = Restore(m, nominal);
                if euler {
                    unwinding::mj_step1(m, d);
                    let (nq, nv) = ((*m).nq as usize, (*m).nv as usize);
                    let out = std::slice::from_raw_parts_mut((*d).qfrc_applied, nv);
                    out.fill(0.0);
                    force(
                        0.0,
                        std::slice::from_raw_parts((*d).qpos, nq),
                        std::slice::from_raw_parts((*d).qvel, nv),
                        out,
                    );
                    unwinding::mj_step2(m, d);
                } else {
                    let t0 = (*d).time;
                    let mut at = |t: f64, q: &[f64], v: &[f64], out: &mut [f64]| force(t - t0, q, v, out);
                    let registered = Registered::new(d, &mut at);
                    unwinding::mj_step(m, d);
                    drop(registered);
                }
                drop(restore);
            }
        });
        if FORCE_PANICKED.with(|p| p.replace(false)) {
            return Err("the custom forcing failed inside a MuJoCo step".into());
        }
        r.map(|_| ())
    }

    /// `mj_forward`: sensors and derived quantities of the current state (no time advance).
    pub fn forward(&mut self) -> Result<(), String> {
        let (m, d) = self.raw();
        // SAFETY: this simulation's model and data.
        guard("mj_forward", || unsafe { unwinding::mj_forward(m, d) })
    }

    /// The constants `(J, k, b)` of a one-degree-of-freedom model that MuJoCo itself reports as
    /// the linear oscillator `J·q̈ + b·q̇ + k·q = f` — one hinge or slide, nothing else acting
    /// (no actuators, equality constraints, contacts, gravity or velocity-dependent bias
    /// forces), checked by evaluating MuJoCo's own dynamics (`mj_forward`: mass matrix, bias
    /// and passive forces) at states across `±range` and speeds up to `speed`, each to 1e-12
    /// relative — or `None`. The state is left as it was.
    pub fn linear_oscillator(&mut self, range: f64, speed: f64) -> Result<Option<(f64, f64, f64)>, String> {
        let m = self.model();
        if m.nv != 1 || m.nq != 1 || m.nu != 0 || m.neq != 0 || m.na != 0 || m.nmocap != 0 {
            return Ok(None);
        }
        let saved = self.state();
        let mut probe = |q: f64, v: f64| -> Result<(f64, f64, f64), String> {
            self.set_qpos_qvel(&[(0, q)], &[(0, v)])?;
            let diag = self.inertia_diag()?[0];
            // SAFETY: nv = 1: one entry each
            let (bias, passive, applied) =
                unsafe { (*self.data().qfrc_bias, *self.data().qfrc_passive, *self.data().qfrc_applied) };
            Ok((diag, bias + applied, passive))
        };
        let (j0, b0, p0) = probe(0.0, 0.0)?;
        let (_, _, pk) = probe(range, 0.0)?;
        let (_, _, pb) = probe(0.0, speed)?;
        let k = -(pk - p0) / range;
        let b = -(pb - p0) / speed;
        let mut linear = j0 > 0.0 && b0 == 0.0 && p0 == 0.0 && k > 0.0 && b >= 0.0;
        for &(q, v) in &[(-range, 0.3 * speed), (0.5 * range, -speed), (range, speed), (-0.1 * range, 0.0)] {
            let (jq, bq, pq) = probe(q, v)?;
            let scale = (k * q).abs() + (b * v).abs();
            linear &= (jq - j0).abs() <= 1e-12 * j0
                && bq.abs() <= 1e-12 * scale
                && (pq + k * q + b * v).abs() <= 1e-12 * scale;
        }
        self.set_state(&saved)?;
        Ok(linear.then_some((j0, k, b)))
    }

    /// Writes a one-DOF model's position, velocity and time after an integration done outside
    /// MuJoCo ([`crate::scanner`]'s path for a linear oscillator): what MuJoCo's own step would
    /// have left in the integration state, without recomputing derived quantities.
    pub fn put_state(&mut self, qadr: usize, q: f64, dadr: usize, v: f64, time: f64) {
        let (_, d) = self.raw();
        // SAFETY: addresses from joint(); one f64 each.
        unsafe {
            *(*d).qpos.add(qadr) = q;
            *(*d).qvel.add(dadr) = v;
            (*d).time = time;
        }
    }

    /// What a `gyro` sensor on site `site` reads at the current state — the site's angular
    /// velocity in its own frame, by MuJoCo's own functions (`mj_kinematics`, `mj_comPos`,
    /// `mj_comVel`, `mj_objectVelocity`, the same calls `mj_forward` makes for the sensor, so the
    /// same bits) — without the rest of `mj_forward` (mass matrix, forces, acceleration): the
    /// rate at the end of a step, which the next step's own `mj_forward` recomputes anyway.
    pub fn site_rate(&mut self, site: usize) -> Result<[f64; 3], String> {
        let (m, d) = self.raw();
        // SAFETY: this simulation's model and data; `site` from the sensor table (< nsite).
        guard("the gyro's kinematics", || unsafe {
            unwinding::mj_kinematics(m, d);
            unwinding::mj_comPos(m, d);
            unwinding::mj_comVel(m, d);
            let mut v = [0.0f64; 6];
            mujoco_c::mj_objectVelocity(m, d, mjtObj::mjOBJ_SITE as i32, site as i32, &mut v, 1);
            [v[0], v[1], v[2]]
        })
    }

    /// Whether the model's dynamics are exactly what [`Sim::evaluate`] computes: joints that are
    /// slides and hinges only (`nq = nv`, positions integrate as `q + h·v`), no actuators,
    /// tendons, equality constraints, flexes, plugins or activations, no joint limits, friction
    /// loss or contacts: then MuJoCo's acceleration is `M⁻¹·(passive − bias + applied)`.
    pub fn is_unconstrained_chain(&self) -> bool {
        let m = self.model();
        let contacts_off = m.opt.disableflags & (mujoco_c::mjtDisableBit::mjDSBL_CONTACT as i32) != 0
            || m.opt.disableflags & (mujoco_c::mjtDisableBit::mjDSBL_CONSTRAINT as i32) != 0;
        if m.nq != m.nv || m.nu != 0 || m.ntendon != 0 || m.neq != 0 || m.nflex != 0 || m.nplugin != 0 || m.na != 0 {
            return false;
        }
        if !contacts_off {
            return false;
        }
        // SAFETY: the arrays have njnt / nv entries.
        unsafe {
            (0..m.njnt as usize).all(|j| {
                let t = *m.jnt_type.add(j);
                (t == mujoco_c::mjtJoint::mjJNT_SLIDE as i32 || t == mujoco_c::mjtJoint::mjJNT_HINGE as i32)
                    && !*m.jnt_limited.add(j)
            }) && (0..m.nv as usize).all(|i| *m.dof_frictionloss.add(i) == 0.0)
        }
    }

    /// The position- and velocity-dependent quantities of the current state that the dynamics
    /// need — MuJoCo's own `mj_kinematics`, `mj_comPos`, `mj_crb`, `mj_factorM` (the mass
    /// matrix and its factor), `mj_comVel`, `mj_passive`, `mj_rne` (the bias forces) — without
    /// the rest of `mj_forward` (collision, constraints, actuation, sensors, energy): for a model
    /// [`Sim::is_unconstrained_chain`] accepts, what `mj_forward` would compute for them.
    pub fn evaluate(&mut self) -> Result<(), String> {
        let (m, d) = self.raw();
        // SAFETY: this simulation's model and data.
        guard("the dynamics", || unsafe {
            unwinding::mj_kinematics(m, d);
            unwinding::mj_comPos(m, d);
            unwinding::mj_crb(m, d);
            unwinding::mj_factorM(m, d);
            unwinding::mj_comVel(m, d);
            unwinding::mj_passive(m, d);
            unwinding::mj_rne(m, d, 0, (*d).qfrc_bias);
        })
    }

    /// The acceleration `M⁻¹·(qfrc_passive − qfrc_bias + f)` of the state last evaluated
    /// ([`Sim::evaluate`] or `mj_forward`) under the generalized forces `f` (nv numbers) into
    /// `out`.
    pub fn acceleration(&self, f: &[f64], out: &mut [f64]) {
        let nv = self.model().nv as usize;
        assert!(f.len() == nv && out.len() == nv, "force and acceleration need nv = {nv} entries");
        assert!(nv <= MAX_NV);
        let mut rhs = [0.0f64; MAX_NV];
        // SAFETY: qfrc_passive, qfrc_bias have nv entries; mj_solveM reads the factor of qM and
        // writes only x (out).
        unsafe {
            let d = self.data();
            for i in 0..nv {
                rhs[i] = *d.qfrc_passive.add(i) - *d.qfrc_bias.add(i) + f[i];
            }
            mujoco_c::mj_solveM(
                self.model(),
                self.data() as *const mjData as *mut mjData,
                out.as_mut_ptr(),
                rhs.as_ptr(),
                1,
            );
        }
    }

    /// Sets positions, velocities and the time (no recomputation; [`Sim::evaluate`] follows).
    pub fn put_qv(&mut self, q: &[(usize, f64)], v: &[(usize, f64)], time: f64) {
        let (_, d) = self.raw();
        // SAFETY: addresses from joint() (< nq, < nv).
        unsafe {
            for &(a, x) in q {
                *(*d).qpos.add(a) = x;
            }
            for &(a, x) in v {
                *(*d).qvel.add(a) = x;
            }
            (*d).time = time;
        }
    }

    /// The gyro reading on site `site` from the kinematics last evaluated (no recomputation).
    pub fn site_rate_evaluated(&mut self, site: usize) -> [f64; 3] {
        let (m, d) = self.raw();
        let mut v = [0.0f64; 6];
        // SAFETY: this simulation's model and data, `site` < nsite.
        unsafe { mujoco_c::mj_objectVelocity(m, d, mjtObj::mjOBJ_SITE as i32, site as i32, &mut v, 1) };
        [v[0], v[1], v[2]]
    }

    /// A named joint's axis (in its body's frame as the joints before it left it).
    pub fn joint_axis(&self, name: &str) -> Result<[f64; 3], String> {
        let j = self.joint_id(name)?;
        // SAFETY: j < njnt; jnt_axis has 3 entries per joint.
        Ok(unsafe { [0, 1, 2].map(|i| *self.model().jnt_axis.add(3 * j + i)) })
    }

    /// Whether a named joint is a slide (else hinge, ball or free).
    pub fn joint_is_slide(&self, name: &str) -> Result<bool, String> {
        let j = self.joint_id(name)?;
        // SAFETY: j < njnt.
        Ok(unsafe { *self.model().jnt_type.add(j) } == mujoco_c::mjtJoint::mjJNT_SLIDE as i32)
    }

    /// A named joint's stiffness and damping (its first DOF's).
    pub fn joint_spring(&self, name: &str) -> Result<(f64, f64), String> {
        let (_, dof) = self.joint(name)?;
        Ok(self.spring(self.joint_id(name)?, dof))
    }

    /// The full joint-space inertia matrix (row-major, nv × nv) of the state last forwarded.
    pub fn mass_matrix(&mut self) -> Result<Vec<f64>, String> {
        let nv = self.model().nv as usize;
        let mut full = vec![0.0; nv * nv];
        let (m, d) = self.raw();
        // SAFETY: full has nv*nv entries; qM was computed by the last mj_forward.
        unsafe { mujoco_c::mj_fullM(m, d, full.as_mut_ptr()) };
        Ok(full)
    }

    /// `qfrc_bias` and `qfrc_passive` of the state last forwarded.
    pub fn bias_and_passive(&self) -> (Vec<f64>, Vec<f64>) {
        let nv = self.model().nv as usize;
        // SAFETY: both arrays have nv entries.
        unsafe {
            let d = self.data();
            (
                std::slice::from_raw_parts(d.qfrc_bias, nv).to_vec(),
                std::slice::from_raw_parts(d.qfrc_passive, nv).to_vec(),
            )
        }
    }

    /// The object id of a named sensor (its site, body, joint...).
    pub fn sensor_object(&self, name: &str) -> Result<usize, String> {
        let s = self.id(mjtObj::mjOBJ_SENSOR, name).ok_or_else(|| format!("the MJCF has no sensor named {name:?}"))?;
        // SAFETY: s < nsensor.
        Ok(unsafe { *self.model().sensor_objid.add(s) } as usize)
    }

    /// The integration state (`mjSTATE_INTEGRATION`).
    pub fn state(&self) -> Vec<f64> {
        self.data.state(STATE_INTEGRATION).into_vec()
    }

    /// The integration state into `buf` (resized once; no allocation after the first call):
    /// the checkpoint a communication step takes before it starts.
    pub fn state_into(&self, buf: &mut Vec<f64>) {
        let need = self.data.model().state_size(STATE_INTEGRATION);
        buf.resize(need, 0.0);
        // SAFETY: buf holds mj_stateSize numbers; model and data are this simulation's.
        unsafe { mujoco_c::mj_getState(self.model(), self.data(), buf.as_mut_ptr(), STATE_INTEGRATION as i32) };
    }

    /// The state an FMU state holds (see [`Sim`]).
    pub fn save(&self) -> SimState {
        SimState {
            device: self.device.to_string(),
            mjcf_hash: self.mjcf_hash,
            timestep: self.timestep,
            state: self.state(),
        }
    }

    /// Restores a saved state (untrusted bytes) into this simulation, which must have been
    /// loaded from the same device folder with the same timestep: the device name, the MJCF
    /// hash and the timestep must match, the state must have exactly `mj_stateSize` numbers,
    /// all finite, and its time must be `time` (the FMU's time since its start; `scale` the
    /// magnitude of the absolute times it was computed from). MuJoCo sums its substeps into
    /// its time, so the two agree to 1e-6 relative only (1e9 substeps round by ~1e-7); a forged
    /// time is far off. Nothing is changed unless everything holds.
    pub fn restore(&mut self, s: &SimState, time: f64, scale: f64) -> Result<(), String> {
        if s.device != *self.device {
            return Err(format!(
                "the saved simulation is of device {:?}, this instance loaded {:?}",
                s.device, self.device
            ));
        }
        if s.mjcf_hash != self.mjcf_hash {
            return Err(format!(
                "the saved simulation's MJCF (hash {:016x}) is not the one this instance loaded from resources/{} (hash {:016x})",
                s.mjcf_hash, self.device, self.mjcf_hash
            ));
        }
        if s.timestep.to_bits() != self.timestep.to_bits() {
            return Err(format!(
                "the saved simulation's timestep {:e} s is not this instance's {:e} s",
                s.timestep, self.timestep
            ));
        }
        let need = self.data.model().state_size(STATE_INTEGRATION);
        if s.state.len() != need {
            return Err(format!("the saved MuJoCo state has {} numbers, this model needs {need}", s.state.len()));
        }
        if let Some((i, x)) = s.state.iter().enumerate().find(|(_, x)| !x.is_finite()) {
            return Err(format!("the saved MuJoCo state holds a non-finite number {x} at position {i}"));
        }
        let t = s.state[0];
        let tol = 1e-6 * time.abs().max(scale.abs()).max(self.timestep);
        if (t - time).abs() > tol {
            return Err(format!(
                "the saved MuJoCo time {t:e} s does not match the instance's time since its start {time:e} s"
            ));
        }
        let backup = self.state();
        if let Err(e) = self.set_state(&s.state) {
            self.set_state(&backup)?;
            return Err(e);
        }
        Ok(())
    }

    /// Sets the integration state and recomputes the derived quantities.
    pub fn set_state(&mut self, s: &[f64]) -> Result<(), String> {
        let need = self.data.model().state_size(STATE_INTEGRATION);
        if s.len() != need {
            return Err(format!("the saved MuJoCo state has {} numbers, this model needs {need}", s.len()));
        }
        self.data.set_state(s, STATE_INTEGRATION).map_err(|e| format!("MuJoCo mj_setState: {e}"))?;
        self.forward()
    }

    /// Count of each MuJoCo warning type so far (bad qpos/qvel/qacc, ...).
    pub fn warning_count(&self) -> i32 {
        self.data().warning.iter().map(|w| w.number).sum()
    }

    // ---- names and device constants ----------------------------------------------------

    fn id(&self, kind: mjtObj, name: &str) -> Option<usize> {
        let c = std::ffi::CString::new(name).ok()?;
        // SAFETY: valid model, NUL-terminated name.
        let id = unsafe { mujoco_c::mj_name2id(self.model(), kind as i32, c.as_ptr()) };
        (id >= 0).then_some(id as usize)
    }

    /// (qpos address, dof address) of a named joint.
    pub fn joint(&self, name: &str) -> Result<(usize, usize), String> {
        let j = self.id(mjtObj::mjOBJ_JOINT, name).ok_or_else(|| format!("the MJCF has no joint named {name:?}"))?;
        // SAFETY: j < njnt.
        unsafe {
            let m = self.model();
            Ok((*m.jnt_qposadr.add(j) as usize, *m.jnt_dofadr.add(j) as usize))
        }
    }

    /// Address in `sensordata` of a named sensor, checking its dimension.
    pub fn sensor(&self, name: &str, dim: usize) -> Result<usize, String> {
        let s = self.id(mjtObj::mjOBJ_SENSOR, name).ok_or_else(|| format!("the MJCF has no sensor named {name:?}"))?;
        // SAFETY: s < nsensor.
        unsafe {
            let m = self.model();
            let d = *m.sensor_dim.add(s) as usize;
            if d != dim {
                return Err(format!("sensor {name:?} has dimension {d}, expected {dim}"));
            }
            Ok(*m.sensor_adr.add(s) as usize)
        }
    }

    /// The values of `<custom><numeric name=...>`.
    pub fn numeric(&self, name: &str) -> Result<Vec<f64>, String> {
        let i = self
            .id(mjtObj::mjOBJ_NUMERIC, name)
            .ok_or_else(|| format!("the MJCF has no <custom><numeric name={name:?}>"))?;
        // SAFETY: i < nnumeric; adr/size index numeric_data.
        unsafe {
            let m = self.model();
            let adr = *m.numeric_adr.add(i) as usize;
            let n = *m.numeric_size.add(i) as usize;
            Ok((0..n).map(|k| *m.numeric_data.add(adr + k)).collect())
        }
    }

    /// A numeric with exactly one value.
    pub fn scalar(&self, name: &str) -> Result<f64, String> {
        match self.numeric(name)?.as_slice() {
            [x] => Ok(*x),
            v => Err(format!("<numeric name={name:?}> must hold one value, it holds {}", v.len())),
        }
    }

    /// Joint stiffness and damping of a DOF.
    pub fn spring(&self, joint: usize, dof: usize) -> (f64, f64) {
        // SAFETY: indices from `joint()`.
        unsafe {
            let m = self.model();
            (*m.jnt_stiffness.add(joint), *m.dof_damping.add(dof))
        }
    }

    /// Sets a DOF's joint stiffness and damping in the model (a fabricated device's values,
    /// before the first step; MuJoCo reads both at every step).
    pub fn set_spring(&mut self, joint: usize, dof: usize, stiffness: f64, damping: f64) -> Result<(), String> {
        let (nj, nv) = (self.model().njnt as usize, self.model().nv as usize);
        if joint >= nj || dof >= nv || !(stiffness.is_finite() && damping.is_finite()) {
            return Err(format!("joint {joint}/DOF {dof}: stiffness {stiffness:e}, damping {damping:e} cannot be set"));
        }
        // SAFETY: indices checked against the model's sizes; only two numbers of the model change.
        unsafe {
            let m = self.data.model_mut().ffi_mut();
            *m.jnt_stiffness.add(joint) = stiffness;
            *m.dof_damping.add(dof) = damping;
        }
        self.forward()
    }

    /// Scales the mass and the principal inertia of every body by `factor` (a fabricated
    /// device's thickness), before the first step: MuJoCo builds the composite inertia from
    /// `body_mass` and `body_inertia` at every step.
    pub fn scale_inertia(&mut self, factor: f64) -> Result<(), String> {
        if !(factor > 0.0 && factor.is_finite()) {
            return Err(format!("inertia factor {factor:e} must be positive and finite"));
        }
        let nbody = self.model().nbody as usize;
        // SAFETY: body_mass has nbody entries, body_inertia 3·nbody.
        unsafe {
            let m = self.data.model_mut().ffi_mut();
            for b in 0..nbody {
                *m.body_mass.add(b) *= factor;
                for j in 0..3 {
                    *m.body_inertia.add(3 * b + j) *= factor;
                }
            }
        }
        // the constants MuJoCo derives from the inertia at compile time (dof_M0 of simple
        // bodies, subtree masses, inverse weights) follow the new values
        let (m, d) = self.raw();
        guard("mj_setConst", || unsafe { unwinding::mj_setConst(m, d) })?;
        self.forward()
    }

    /// Joint id of a named joint.
    pub fn joint_id(&self, name: &str) -> Result<usize, String> {
        self.id(mjtObj::mjOBJ_JOINT, name).ok_or_else(|| format!("the MJCF has no joint named {name:?}"))
    }

    /// Diagonal of the joint-space inertia matrix at the current configuration.
    pub fn inertia_diag(&mut self) -> Result<Vec<f64>, String> {
        self.forward()?;
        let nv = self.model().nv as usize;
        let mut full = vec![0.0; nv * nv];
        let (m, d) = self.raw();
        // SAFETY: full has nv*nv entries; qM was computed by mj_forward.
        unsafe { mujoco_c::mj_fullM(m, d, full.as_mut_ptr()) };
        Ok((0..nv).map(|i| full[i * nv + i]).collect())
    }

    /// The device folder's name.
    pub fn device(&self) -> &str {
        &self.device
    }

    pub fn qpos(&self, adr: usize) -> f64 {
        // SAFETY: adr < nq (from joint()).
        unsafe { *self.data().qpos.add(adr) }
    }
    pub fn qvel(&self, adr: usize) -> f64 {
        // SAFETY: adr < nv (from joint()).
        unsafe { *self.data().qvel.add(adr) }
    }
    pub fn sensordata(&self, adr: usize) -> f64 {
        // SAFETY: adr < nsensordata (from sensor()).
        unsafe { *self.data().sensordata.add(adr) }
    }

    /// Sets position and velocity of DOFs (before the first step) and recomputes.
    pub fn set_qpos_qvel(&mut self, qpos: &[(usize, f64)], qvel: &[(usize, f64)]) -> Result<(), String> {
        let (_, d) = self.raw();
        // SAFETY: addresses from joint().
        unsafe {
            for &(a, x) in qpos {
                *(*d).qpos.add(a) = x;
            }
            for &(a, x) in qvel {
                *(*d).qvel.add(a) = x;
            }
        }
        self.forward()
    }
}

/// Restores the nominal timestep when dropped (also while unwinding).
struct Restore(*mut mjModel, f64);
impl Drop for Restore {
    fn drop(&mut self) {
        // SAFETY: the model outlives the step call that created this guard.
        unsafe { (*self.0).opt.timestep = self.1 };
    }
}

/// Substeps of a communication step of length `h` with nominal substep `dt`: `n − 1` full
/// steps and a last one of `h − (n − 1)·dt ∈ (0, dt·(1 + 1e-9)]`, so the integration ends
/// exactly at `t + h` and no step is a rounding sliver.
pub fn substeps(h: f64, dt: f64) -> (u64, f64) {
    let n = ((h / dt) * (1.0 - 1e-9)).ceil().max(1.0) as u64;
    let last = h - (n - 1) as f64 * dt;
    (n, last)
}

/// Folder of a device under an FMU's `resources/` (or under `mjcf/` of the repository).
pub fn device_dir(root: &Path, device: &str) -> Result<PathBuf, String> {
    if device.is_empty() || !device.chars().all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-') {
        return Err(format!("model {device:?} is not a device folder name (letters, digits, '_' or '-')"));
    }
    Ok(root.join(device))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn substeps_end_exactly() {
        for &(h, dt) in &[(1e-5, 1e-7), (1e-5, 1.6e-7), (2.5e-7, 1e-7), (1e-7, 1e-7), (3e-8, 1e-7), (1.6e-6, 1.6e-7)] {
            let (n, last) = substeps(h, dt);
            assert!(last > 0.0 && last <= dt * (1.0 + 1e-9), "h {h} dt {dt}: n {n} last {last}");
            let total = (n - 1) as f64 * dt + last;
            assert!((total - h).abs() <= 1e-15 * h, "h {h} dt {dt}: total {total}");
        }
        assert_eq!(substeps(1e-5, 1e-7).0, 100);
        assert_eq!(substeps(1e-5, 1.6e-7).0, 63);
    }
}
