//! MuJoCo plant models of the MEMS devices (SPEC §3.7–3.8, §4.1, §4.4, §5.1, §6.1) and their
//! plant FMUs.
//!
//! - [`mj`]: the MuJoCo glue (error/warning handlers installed before any load, loading a device
//!   folder, one step with custom forcing (RK4: MuJoCo's passive-force callback at every stage;
//!   Euler: between `mj_step1` and `mj_step2`), save/restore);
//! - [`rigid`]: one rigid body on three slides and three hinges in closed form, checked against
//!   MuJoCo's own dynamics at load (the stage's own RK4 steps);
//! - [`profile`], [`scanner`]: the electrostatic micro-scanner (comb torque ½·dC/dθ·V²);
//! - [`stage`], [`gyro`]: the piezo micro-stage (PZT drive, off-axis coupling) and the IMU error
//!   model;
//! - [`fmus`]: the FMU adapters over the shared FMI layer of `fmu-estimator` (the physics
//!   modules know nothing about FMI).
//!
//! The device models themselves are the MJCF folders under `mjcf/` (one per device, with a
//! README of equations and parameters).
#![allow(non_snake_case)]

pub mod fmus;
pub mod gyro;
pub mod mj;
pub mod profile;
pub mod rigid;
pub mod scanner;
pub mod stage;

/// MuJoCo's version string as linked at run time.
pub fn mujoco_version() -> String {
    // SAFETY: returns a static NUL-terminated string.
    unsafe { std::ffi::CStr::from_ptr(mujoco_rs::mujoco_c::mj_versionString()) }.to_string_lossy().into_owned()
}

/// The repository's `mjcf/` folder (for tools and tests run from the workspace).
pub fn repo_mjcf() -> std::path::PathBuf {
    std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..").join("mjcf")
}
