//! Cost per sample of the sensing-circuit FMUs through the FMI layer, beside the bare library
//! calls: `ParallelPlateSensor` and `CombSensor` (ns per sample), and the `AmdmCircuit` chain
//! (simulated seconds per wall second at f_internal = 20 MHz, through the layer and bare).
//!
//! The FMI path loads the real shared object (`target/release/libfmu_estimator_ffi.so`, or
//! `$FMU_FFI_LIB`) with dlopen and calls its exported C functions as an importer would: per
//! sample one fmi2SetReal of the 6 Real inputs, one fmi2DoStep and one fmi2GetReal of the 8
//! outputs. The bare path evaluates the same four dual-axis channels and readout directly.
//! Both run in this one process, interleaved, best of several rounds; the ratio is printed.
//!
//! run: `cargo bench -p fmu-estimator --bench fmi_overhead` (after `./run setup`)
use std::ffi::{c_void, CString};
use std::hint::black_box;
use std::time::Instant;

use fmu_estimator::fmus::amdm_circuit::{AmdmCircuit, ProfileParams};
use fmu_estimator::fmus::comb_sensor::CombSensor;
use fmu_estimator::fmus::parallel_plate_sensor::ParallelPlateSensor;
use fmu_estimator::sensing::amdm::{AmdmChain, AmdmParams};
use fmu_estimator::sensing::comb::comb_readout;
use fmu_estimator::sensing::parallel_plate::{capacitance_dual, Channel, Geometry};
use fmu_export::fmi2::types::*;
use fmu_export::fmi2::Model;
use fmu_export::vars::value_reference;
use mems_core::noise::Rng;
use mems_core::profile::CapacitanceProfile;

type Instantiate = unsafe extern "C" fn(
    fmi2String,
    i32,
    fmi2String,
    fmi2String,
    *const fmi2CallbackFunctions,
    fmi2Boolean,
    fmi2Boolean,
) -> fmi2Component;
type Simple = unsafe extern "C" fn(fmi2Component) -> fmi2Status;
type Setup = unsafe extern "C" fn(fmi2Component, fmi2Boolean, f64, f64, fmi2Boolean, f64) -> fmi2Status;
type RealIo = unsafe extern "C" fn(fmi2Component, *const u32, usize, *mut f64) -> fmi2Status;
type DoStep = unsafe extern "C" fn(fmi2Component, f64, f64, fmi2Boolean) -> fmi2Status;
type Free = unsafe extern "C" fn(fmi2Component);

unsafe fn sym<T: Copy>(lib: *mut c_void, name: &str) -> T {
    let c = CString::new(name).expect("symbol name");
    let p = unsafe { libc::dlsym(lib, c.as_ptr()) };
    assert!(!p.is_null(), "{name} not exported");
    unsafe { std::mem::transmute_copy(&p) }
}

const N: usize = 200_000;

fn main() {
    let path = std::env::var("FMU_FFI_LIB").unwrap_or_else(|_| {
        concat!(env!("CARGO_MANIFEST_DIR"), "/../target/release/libfmu_estimator_ffi.so").to_owned()
    });
    let cpath = CString::new(path.clone()).expect("path");
    let lib = unsafe { libc::dlopen(cpath.as_ptr(), libc::RTLD_NOW | libc::RTLD_LOCAL) };
    assert!(!lib.is_null(), "cannot dlopen {path} (run scripts/setup.sh first)");
    let entry = fmu_estimator::fmus::REGISTRY.iter().find(|e| e.id == "ParallelPlateSensor").expect("registered");
    let guid = CString::new((entry.guid)()).expect("guid");
    let name = CString::new("bench").expect("name");
    let callbacks = fmi2CallbackFunctions::default();

    unsafe {
        let instantiate: Instantiate = sym(lib, "fmi2Instantiate");
        let setup: Setup = sym(lib, "fmi2SetupExperiment");
        let enter: Simple = sym(lib, "fmi2EnterInitializationMode");
        let exit: Simple = sym(lib, "fmi2ExitInitializationMode");
        let set_real: RealIo = sym(lib, "fmi2SetReal");
        let get_real: RealIo = sym(lib, "fmi2GetReal");
        let do_step: DoStep = sym(lib, "fmi2DoStep");
        let free: Free = sym(lib, "fmi2FreeInstance");
        let c = instantiate(name.as_ptr(), fmi2CoSimulation, guid.as_ptr(), std::ptr::null(), &callbacks, 0, 0);
        assert!(!c.is_null());
        let vr = |n: &str| value_reference(ParallelPlateSensor::variables(), n).expect("variable").1;
        // noise on, as in use
        let vr_noise = [vr("noise_sigma")];
        assert_eq!(set_real(c, vr_noise.as_ptr(), 1, [1e-3].as_ptr() as *mut f64), Status::OK);
        assert_eq!(setup(c, 0, 0.0, 0.0, 0, 0.0), Status::OK);
        assert_eq!(enter(c), Status::OK);
        assert_eq!(exit(c), Status::OK);
        let vr_in = ["theta_x", "theta_y", "omega_x", "omega_y", "u_drive", "du_drive"].map(vr);
        let vr_out = ["y_1A", "y_1B", "y_2A", "y_2B", "C_1A", "C_1B", "C_2A", "C_2B"].map(vr);
        let h = 1.6e-6;
        let geometry = Geometry::default();
        let limits = Channel::ALL.map(|ch| geometry.limits(ch));
        let mut rng = Rng::new(1);
        let mut best_fmi = f64::INFINITY;
        let mut best_bare = f64::INFINITY;
        let mut k = 0u64;
        for _round in 0..5 {
            let t0 = Instant::now();
            let mut out = [0.0f64; 8];
            for _ in 0..N {
                let t = k as f64 * h;
                let w = 2.0 * std::f64::consts::PI * 1700.0;
                let inp = [
                    3e-5 * (w * t).sin(),
                    3e-3 * (w * t).sin(),
                    3e-5 * w * (w * t).cos(),
                    3e-3 * w * (w * t).cos(),
                    1.0,
                    0.0,
                ];
                set_real(c, vr_in.as_ptr(), 6, inp.as_ptr() as *mut f64);
                do_step(c, t, h, 1);
                get_real(c, vr_out.as_ptr(), 8, out.as_mut_ptr());
                black_box(&out);
                k += 1;
            }
            best_fmi = best_fmi.min(t0.elapsed().as_secs_f64() / N as f64);

            let t0 = Instant::now();
            for i in 0..N {
                let t = i as f64 * h;
                let w = 2.0 * std::f64::consts::PI * 1700.0;
                let (tx, ty, wx, wy) =
                    (3e-5 * (w * t).sin(), 3e-3 * (w * t).sin(), 3e-5 * w * (w * t).cos(), 3e-3 * w * (w * t).cos());
                let mut y = [0.0f64; 4];
                for (j, lim) in limits.iter().enumerate() {
                    let g = capacitance_dual(lim, black_box(19.2e-6), 1.0, tx, ty);
                    y[j] = -2.40752e7 * (g.dc_dthx * wx + g.dc_dthy * wy) + rng.gaussian(1e-3);
                }
                black_box(&y);
            }
            best_bare = best_bare.min(t0.elapsed().as_secs_f64() / N as f64);
        }
        free(c);

        // ---- CombSensor: SetReal x2, DoStep, GetReal x1 -------------------------------------
        let comb = fmu_estimator::fmus::REGISTRY.iter().find(|e| e.id == "CombSensor").expect("registered");
        let cguid = CString::new((comb.guid)()).expect("guid");
        let cvr = |n: &str| value_reference(CombSensor::variables(), n).expect("variable").1;
        let cc = instantiate(name.as_ptr(), fmi2CoSimulation, cguid.as_ptr(), std::ptr::null(), &callbacks, 0, 0);
        assert!(!cc.is_null());
        assert_eq!(setup(cc, 0, 0.0, 0.0, 0, 0.0), Status::OK);
        assert_eq!(enter(cc), Status::OK);
        assert_eq!(exit(cc), Status::OK);
        let c_in = [cvr("theta"), cvr("omega")];
        let c_out = [cvr("y_cap")];
        let profile = CapacitanceProfile::Gaussian { c0: 1e-12, theta0: 0.05, cb: 5e-12, theta_th: 0.0037 };
        let hc = 2e-6;
        let (mut best_cf, mut best_cb) = (f64::INFINITY, f64::INFINITY);
        let mut kc = 0u64;
        let wm = 2.0 * std::f64::consts::PI * 625.0;
        for _round in 0..5 {
            let t0 = Instant::now();
            let mut y = [0.0f64];
            for _ in 0..N {
                let t = kc as f64 * hc;
                let inp = [0.15 * (wm * t).sin(), 0.15 * wm * (wm * t).cos()];
                set_real(cc, c_in.as_ptr(), 2, inp.as_ptr() as *mut f64);
                do_step(cc, t, hc, 1);
                get_real(cc, c_out.as_ptr(), 1, y.as_mut_ptr());
                black_box(&y);
                kc += 1;
            }
            best_cf = best_cf.min(t0.elapsed().as_secs_f64() / N as f64);
            let t0 = Instant::now();
            for i in 0..N {
                let t = i as f64 * hc;
                let (th, om) = (0.15 * (wm * t).sin(), 0.15 * wm * (wm * t).cos());
                let (_, dc) = profile.eval(black_box(th));
                black_box(comb_readout(dc, om, 10e6, 10.0) + rng.gaussian(0.0435));
            }
            best_cb = best_cb.min(t0.elapsed().as_secs_f64() / N as f64);
        }
        free(cc);

        // ---- AmdmCircuit: 1 ms of simulated time at h = 0.1 us and 1 us ----------------------
        let am = fmu_estimator::fmus::REGISTRY.iter().find(|e| e.id == "AmdmCircuit").expect("registered");
        let aguid = CString::new((am.guid)()).expect("guid");
        let avr = |n: &str| value_reference(AmdmCircuit::variables(), n).expect("variable").1;
        let a_in = [avr("theta"), avr("omega"), avr("v_drive"), avr("dv_drive")];
        let a_out = [avr("y_cap")];
        let mut amdm_rates = Vec::new();
        for &ha in &[1e-7f64, 1e-6] {
            let ca = instantiate(name.as_ptr(), fmi2CoSimulation, aguid.as_ptr(), std::ptr::null(), &callbacks, 0, 0);
            assert!(!ca.is_null());
            assert_eq!(setup(ca, 0, 0.0, 0.0, 0, 0.0), Status::OK);
            assert_eq!(enter(ca), Status::OK);
            assert_eq!(exit(ca), Status::OK);
            let steps = (1e-3 / ha).round() as u64;
            let (wd, wmo) = (2.0 * std::f64::consts::PI * 31.1e3, std::f64::consts::PI * 31.1e3);
            let mut best = f64::INFINITY;
            let mut k = 0u64;
            for _round in 0..3 {
                let t0 = Instant::now();
                let mut y = [0.0f64];
                for _ in 0..steps {
                    let t = k as f64 * ha;
                    let inp = [
                        0.06 * (wmo * t).sin(),
                        0.06 * wmo * (wmo * t).cos(),
                        30.0 + 30.0 * (wd * t).sin(),
                        30.0 * wd * (wd * t).cos(),
                    ];
                    set_real(ca, a_in.as_ptr(), 4, inp.as_ptr() as *mut f64);
                    do_step(ca, t, ha, 1);
                    get_real(ca, a_out.as_ptr(), 1, y.as_mut_ptr());
                    black_box(&y);
                    k += 1;
                }
                best = best.min(t0.elapsed().as_secs_f64());
            }
            free(ca);
            amdm_rates.push((ha, 1e-3 / best));
        }
        // bare chain, same 1 ms at h = 1 us
        let params = AmdmParams::default();
        let mut chain = AmdmChain::new(&params).expect("default chain");
        // the FMU's default profile (Table 5.2's Gaussian), so both paths do the same work
        let prof = ProfileParams {
            kind: 1,
            c0: 5.71e-12,
            theta0: 0.2,
            c1: 0.0,
            theta1: 0.03,
            cb: 9.79e-12,
            a_s: 0.0,
            b_s: 0.0,
        }
        .profile()
        .expect("valid profile");
        let cap = |th: f64| prof.eval(th);
        let mut best_bare_chain = f64::INFINITY;
        let mut k = 0u64;
        for _round in 0..3 {
            let t0 = Instant::now();
            for _ in 0..1000 {
                let t = k as f64 * 1e-6;
                let (wd, wmo) = (2.0 * std::f64::consts::PI * 31.1e3, std::f64::consts::PI * 31.1e3);
                let n = chain.advance(
                    t,
                    1e-6,
                    0.06 * (wmo * t).sin(),
                    0.06 * wmo * (wmo * t).cos(),
                    30.0 + 30.0 * (wd * t).sin(),
                    30.0 * wd * (wd * t).cos(),
                    &cap,
                );
                black_box(n);
                k += 1;
            }
            best_bare_chain = best_bare_chain.min(t0.elapsed().as_secs_f64());
        }

        println!("CombSensor (Gaussian), best of 5 rounds of {N} samples:");
        println!("  through the FMI layer (SetReal x2, DoStep, GetReal x1): {:8.1} ns/sample", best_cf * 1e9);
        println!("  bare library call (profile + readout + noise):          {:8.1} ns/sample", best_cb * 1e9);
        println!("AmdmCircuit chain at f_internal = 20 MHz (1 ms of simulated time, best of 3):");
        for (ha, rate) in &amdm_rates {
            println!(
                "  through the FMI layer, h = {:.1} us: {:6.3} simulated s per wall s ({:.1} ns per internal sample)",
                ha * 1e6,
                rate,
                1e9 / (rate * 20e6)
            );
        }
        println!(
            "  bare AmdmChain::advance, h = 1.0 us:  {:6.3} simulated s per wall s ({:.1} ns per internal sample)",
            1e-3 / best_bare_chain,
            best_bare_chain / 20e3 * 1e9
        );
        println!("ParallelPlateSensor, 4 channels dual axis, best of 5 rounds of {N} samples:");
        println!(
            "  through the FMI layer (dlopen'd .so: SetReal x6, DoStep, GetReal x8): {:8.1} ns/sample",
            best_fmi * 1e9
        );
        println!(
            "  bare library call (4 x capacitance_dual + readout + noise):        {:8.1} ns/sample",
            best_bare * 1e9
        );
        println!(
            "  layer overhead: {:.1} ns/sample ({:.2}x the bare call)",
            (best_fmi - best_bare) * 1e9,
            best_fmi / best_bare
        );
    }
}
