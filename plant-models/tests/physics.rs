//! The MuJoCo glue and the plants, from Rust: errors come back as values with MuJoCo's text
//! (the process survives), a communication step of any length ends exactly at t + h, a cloned
//! or restored simulation continues bit for bit like the original, and a saved state is
//! restored only into the device it came from.
use std::ffi::c_uint;
use std::path::PathBuf;

use mujoco_rs::mujoco_c::mjModel;
use plant_models::gyro::GyroParams;
use plant_models::mj::{guard, Sim};
use plant_models::scanner::{Scanner, ScannerConfig};
use plant_models::stage::{Stage, StageConfig};

fn mjcf(device: &str) -> PathBuf {
    plant_models::repo_mjcf().join(device)
}

fn cfg() -> ScannerConfig {
    ScannerConfig {
        timestep: None,
        theta_start: 0.01,
        omega_start: 0.0,
        v_bias: 10.0,
        v_carrier: 0.0,
        t_noise: 300.0,
        seed: 7,
        device_seed: 0,
    }
}

fn gyro() -> GyroParams {
    GyroParams {
        rate: 7994.0,
        phase: 37e-6,
        sf: [1.0, 1.0, 1.0],
        sf_tc: -4.2414e-3,
        cross: [[0.0, 0.01, 0.0], [0.0; 3], [0.0; 3]],
        bias: [0.01, 0.0, 0.0],
        bias_tc: 0.0,
        noise: 1e-3,
        full_scale: 0.0,
        lsb: 0.0,
    }
}

fn temp_device(name: &str, edit: impl Fn(&str) -> String) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("plant-models-test-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("temp dir");
    for f in ["scene.xml", "scanner_ch4.xml"] {
        let text = std::fs::read_to_string(mjcf("scanner_ch4").join(f)).expect("read MJCF");
        let text = if f == "scanner_ch4.xml" { edit(&text) } else { text };
        std::fs::write(dir.join(f), text).expect("write MJCF");
    }
    dir
}

#[test]
fn a_broken_or_missing_mjcf_is_an_error_with_mujocos_message() {
    let bad = temp_device("bogus", |t| t.replace("<joint name=\"tilt\"", "<joint bogus=\"1\" name=\"tilt\""));
    let e = Scanner::load(&bad, cfg()).expect_err("a schema violation must be refused");
    assert!(e.contains("Schema violation") && e.contains("bogus"), "{e}");
    let truncated = temp_device("truncated", |t| t.replace("</mujoco>", ""));
    let e = Scanner::load(&truncated, cfg()).expect_err("malformed XML must be refused");
    assert!(e.contains("XML"), "{e}");
    let e = Scanner::load(&mjcf("no_such_device"), cfg()).expect_err("a missing MJCF must be refused");
    assert!(e.contains("Error opening file"), "{e}");
    let no_numeric = temp_device("nonumeric", |t| t.replace("name=\"drive_width\"", "name=\"drive_widths\""));
    let e = Scanner::load(&no_numeric, cfg()).expect_err("a missing device constant must be refused");
    assert!(e.contains("drive_width"), "{e}");
    // and the process goes on: a good device still loads and steps
    let mut s = Scanner::load(&mjcf("scanner_ch4"), cfg()).expect("the repository's MJCF loads");
    s.advance(0.0, 1e-5, 0.0, 0.0).expect("steps");
}

#[allow(clashing_extern_declarations)]
mod raw {
    use super::*;
    extern "C-unwind" {
        pub fn mj_stateSize(m: *const mjModel, sig: c_uint) -> std::ffi::c_int;
    }
}

#[test]
fn an_mju_error_inside_a_guarded_call_becomes_an_err_and_mujoco_keeps_working() {
    let mut sim = Sim::load(&mjcf("scanner_ch5"), None).expect("loads");
    let m: *const mjModel = sim.model();
    // an invalid state signature makes MuJoCo call mju_error; the installed hook unwinds to guard
    let r = guard("mj_stateSize", || unsafe { raw::mj_stateSize(m, 1 << 30) });
    let e = r.expect_err("mju_error must come back as Err");
    assert!(e.contains("MuJoCo error during mj_stateSize"), "{e}");
    assert!(e.to_lowercase().contains("signature"), "{e}");
    sim.step(1e-8, |_, _, _, _| {}).expect("the same model still steps");
}

#[test]
fn a_step_of_any_length_ends_exactly_at_t_plus_h_and_equals_its_substeps() {
    let mut a = Scanner::load(&mjcf("scanner_ch4"), ScannerConfig { t_noise: 0.0, ..cfg() }).expect("loads");
    let dt = a.timestep();
    let mut b = a.clone();
    // 2.5 substeps in one call vs. dt, dt, dt/2 in three calls
    a.advance(0.0, 2.5 * dt, 40.0, 0.0).expect("steps");
    // (the last substep is what `substeps` leaves, 2.5·dt − 2·dt, which need not be 0.5·dt's bits)
    for (t0, h) in [(0.0, dt), (dt, dt), (2.0 * dt, 2.5 * dt - 2.0 * dt)] {
        b.advance(t0, h, 40.0, 0.0).expect("steps");
    }
    assert_eq!(a.theta().to_bits(), b.theta().to_bits());
    assert_eq!(a.omega().to_bits(), b.omega().to_bits());
    assert!((a.sim().time() - 2.5 * dt).abs() <= 1e-15 * dt, "MuJoCo time {} vs {}", a.sim().time(), 2.5 * dt);
    // a long step that is no multiple of the timestep
    let mut c = Scanner::load(&mjcf("scanner_ch4"), cfg()).expect("loads");
    let h = 1.234567e-5;
    c.advance(0.0, h, 30.0, 1e5).expect("steps");
    assert!((c.sim().time() - h).abs() <= 1e-12 * h, "MuJoCo time {} vs {h}", c.sim().time());
}

#[test]
fn clones_and_restored_copies_continue_bit_for_bit() {
    let scfg5 = ScannerConfig { t_noise: 300.0, ..cfg() };
    let mut s = Scanner::load(&mjcf("scanner_ch5"), scfg5).expect("loads");
    s.advance(0.0, 1e-6, 45.0, 1e6).expect("steps");
    let c = s.clone();
    // what an FMU state holds, through bytes, restored into a freshly loaded scanner
    let bytes = bincode::serialize(&s.save()).expect("serialises");
    let mut d = Scanner::load(&mjcf("scanner_ch5"), scfg5).expect("loads");
    d.restore(&bincode::deserialize(&bytes).expect("deserialises"), 1e-6, 1e-6).expect("restores");
    let mut c = c;
    for k in 1..50 {
        let t = k as f64 * 1e-6;
        for x in [&mut s, &mut c, &mut d] {
            x.advance(t, 1e-6, 30.0 + 30.0 * (2e5 * t).sin(), 0.0).expect("steps");
        }
    }
    for x in [&c, &d] {
        assert_eq!(x.theta().to_bits(), s.theta().to_bits());
        assert_eq!(x.omega().to_bits(), s.omega().to_bits());
    }

    let scfg =
        StageConfig { timestep: None, compensation: true, stiffness_scale: 1.0, gyro: gyro(), seed: 3, device_seed: 0 };
    let mut st = Stage::load(&mjcf("piezo_stage"), scfg, 0.0).expect("loads");
    st.advance(0.0, 1e-4, [0.2, 1.0, 0.3], 30.0).expect("steps");
    let mut sc = st.clone();
    let mut sd = Stage::load(&mjcf("piezo_stage"), scfg, 0.0).expect("loads");
    let saved = bincode::deserialize(&bincode::serialize(&st.save()).expect("ser")).expect("de");
    sd.restore(&saved, 1e-4, 1e-4).expect("restores");
    for k in 1..40 {
        let t = k as f64 * 1e-4;
        let u = [0.0, (1e4 * t).sin(), 0.0];
        for x in [&mut st, &mut sc, &mut sd] {
            x.advance(t, 1e-4, u, 30.0).expect("steps");
        }
    }
    for x in [&sc, &sd] {
        for i in 0..6 {
            assert_eq!(x.q(i).to_bits(), st.q(i).to_bits());
        }
        assert_eq!(x.gyro.output.map(f64::to_bits), st.gyro.output.map(f64::to_bits));
    }
    assert!(st.gyro.samples() > 25, "{} gyro samples in 4 ms at 8 kHz", st.gyro.samples());
}

#[test]
fn a_saved_simulation_is_restored_only_into_the_device_it_came_from() {
    let mut a = Scanner::load(&mjcf("scanner_ch4"), cfg()).expect("loads");
    a.advance(0.0, 1e-5, 20.0, 0.0).expect("steps");
    let saved = a.save();
    let fresh = || Scanner::load(&mjcf("scanner_ch4"), cfg()).expect("loads");
    fresh().restore(&saved, 1e-5, 1e-5).expect("its own device");
    let refused = |mut into: Scanner, s: &plant_models::scanner::ScannerState, t: f64, needle: &str| {
        let before = into.save();
        let e = into.restore(s, t, t).expect_err(needle);
        assert!(e.contains(needle), "{needle}: {e}");
        assert_eq!(into.save(), before, "a refused restore changed the simulation");
    };
    // the same folder name, an edited MJCF (another device of that name): another hash
    let root = std::env::temp_dir().join(format!("plant-models-test-{}-hash", std::process::id()));
    let dir = root.join("scanner_ch4");
    std::fs::create_dir_all(&dir).expect("temp dir");
    for f in ["scene.xml", "scanner_ch4.xml"] {
        let text = std::fs::read_to_string(mjcf("scanner_ch4").join(f)).expect("read MJCF");
        std::fs::write(
            dir.join(f),
            if f == "scene.xml" { text } else { text.replacen("<mujoco", "<!-- edited -->\n<mujoco", 1) },
        )
        .expect("write");
    }
    refused(Scanner::load(&dir, cfg()).expect("loads"), &saved, 1e-5, "hash");
    let _ = std::fs::remove_dir_all(&root);
    refused(Scanner::load(&mjcf("scanner_ch5"), cfg()).expect("loads"), &saved, 1e-5, "device");
    let mut s = saved.clone();
    s.sim.state.pop();
    refused(fresh(), &s, 1e-5, "numbers");
    let mut s = saved.clone();
    s.sim.state.extend([0.0; 1000]);
    refused(fresh(), &s, 1e-5, "numbers");
    let mut s = saved.clone();
    s.sim.state[1] = f64::NAN;
    refused(fresh(), &s, 1e-5, "non-finite");
    refused(fresh(), &saved, 2e-5, "time");
    let mut s = saved.clone();
    s.sim.timestep *= 0.5;
    refused(fresh(), &s, 1e-5, "timestep");

    // the stage's gyro clock must agree with the FMU time
    let scfg =
        StageConfig { timestep: None, compensation: true, stiffness_scale: 1.0, gyro: gyro(), seed: 3, device_seed: 0 };
    let mut st = Stage::load(&mjcf("piezo_stage"), scfg, 0.0).expect("loads");
    st.advance(0.0, 1e-3, [0.0, 1.0, 0.0], 30.0).expect("steps");
    let saved = st.save();
    let sfresh = || Stage::load(&mjcf("piezo_stage"), scfg, 0.0).expect("loads");
    sfresh().restore(&saved, 1e-3, 1e-3).expect("its own state");
    let e = sfresh().restore(&saved, 2e-3, 1e-3).expect_err("gyro time");
    assert!(e.contains("gyro"), "{e}");
    // a gyro clock from a stage that has run ten times longer
    let mut g = saved.clone();
    let mut far = Stage::load(&mjcf("piezo_stage"), scfg, 0.0).expect("loads");
    far.advance(0.0, 1e-2, [0.0, 1.0, 0.0], 30.0).expect("steps");
    g.gyro = far.save().gyro;
    let e = sfresh().restore(&g, 1e-3, 1e-3).expect_err("gyro clock");
    assert!(e.contains("gyro"), "{e}");
    let mut ns = saved.clone();
    ns.started = false;
    assert!(sfresh().restore(&ns, 1e-3, 1e-3).is_err(), "a stage that has moved cannot claim not to have stepped");
}

#[test]
fn the_devices_have_the_specified_constants() {
    let s = Scanner::load(&mjcf("scanner_ch4"), cfg()).expect("loads");
    let (wn, z) = s.dev.modal();
    assert!(
        (wn / (2.0 * std::f64::consts::PI) / 624.6 - 1.0).abs() < 1e-9 && (z / 0.0066 - 1.0).abs() < 1e-9,
        "{wn} {z}"
    );
    // scanner_ch5: J and b of Table 5.2; the joint carries the mechanical stiffness behind Table
    // 5.2's k, which the dissertation identified under a 23.76 V DC bias on the same electrodes:
    // k_mech = k_identified − V_bias²·Σ Cᵢ/wᵢ² (README), with Σ Cᵢ/wᵢ² = −½C''(0) of the MJCF's profile
    let s = Scanner::load(&mjcf("scanner_ch5"), cfg()).expect("loads");
    assert_eq!((s.dev.inertia, s.dev.damping), (1.15e-14, 5.95e-12));
    let k_id = s.sim().scalar("identified_k").expect("identified_k");
    let v_id = s.sim().scalar("identified_bias").expect("identified_bias");
    assert_eq!((k_id, v_id), (1.10e-4, 23.76));
    let k_mech = k_id - v_id * v_id * s.dev.drive.stiffness_per_v2();
    assert!((s.dev.stiffness / k_mech - 1.0).abs() < 1e-12, "stiffness {:e} vs k_mech {k_mech:e}", s.dev.stiffness);
    assert!((s.dev.stiffness / 1.0807586768e-4 - 1.0).abs() < 1e-12, "{:e}", s.dev.stiffness);
    let st = Stage::load(
        &mjcf("piezo_stage"),
        StageConfig { timestep: None, compensation: true, stiffness_scale: 1.0, gyro: gyro(), seed: 1, device_seed: 0 },
        0.0,
    )
    .expect("loads");
    assert!((st.dev.b_c() / 3782.5 - 1.0).abs() < 1e-12, "b_c {}", st.dev.b_c());
    let f: Vec<f64> = st.dev.modes().iter().map(|m| m.0 / (2.0 * std::f64::consts::PI)).collect();
    for (got, want) in f.iter().zip([3000.0, 3000.0, 1002.0, 1716.0, 1714.5, 2500.0]) {
        assert!((got / want - 1.0).abs() < 1e-9, "{f:?}");
    }
}

/// Main-axis (Y tilt) ring-down frequency [Hz] measured from the MuJoCo trajectory: mean period
/// between interpolated upward zero crossings over 20 ms after a 0.5 ms pulse.
fn ringdown_frequency(scale: f64) -> f64 {
    let cfg = StageConfig {
        timestep: None,
        compensation: true,
        stiffness_scale: scale,
        gyro: gyro(),
        seed: 1,
        device_seed: 0,
    };
    let mut st = Stage::load(&mjcf("piezo_stage"), cfg, 0.0).expect("loads");
    let h = 1.6e-6;
    let mut ups = Vec::new();
    let mut prev = st.q(4);
    for k in 0..12_500 {
        let t = k as f64 * h;
        let u = if t < 5e-4 { [0.0, 1.0, 0.0] } else { [0.0; 3] };
        st.advance(t, h, u, 22.9).expect("steps");
        let q = st.q(4);
        if t > 1e-3 && prev < 0.0 && q >= 0.0 {
            ups.push(t + h * (-prev / (q - prev)));
        }
        prev = q;
    }
    (ups.len() - 1) as f64 / (ups[ups.len() - 1] - ups[0])
}

#[test]
fn the_stiffness_scale_moves_the_tilt_modes_by_its_square_root() {
    let st = Stage::load(
        &mjcf("piezo_stage"),
        StageConfig {
            timestep: None,
            compensation: true,
            stiffness_scale: 1.02,
            gyro: gyro(),
            seed: 1,
            device_seed: 0,
        },
        0.0,
    )
    .expect("loads");
    let f4 = st.dev.modes()[4].0 / (2.0 * std::f64::consts::PI);
    assert!((f4 / (1714.5 * 1.02f64.sqrt()) - 1.0).abs() < 1e-9, "{f4}");
    // and the simulated device really rings at it (the extra spring is applied as a force)
    let (f0, f2) = (ringdown_frequency(1.0), ringdown_frequency(1.02));
    assert!((f0 / 1714.5 - 1.0).abs() < 2e-4, "nominal ring-down at {f0} Hz");
    assert!((f2 / f0 / 1.02f64.sqrt() - 1.0).abs() < 2e-4, "ring-down {f0} -> {f2} Hz");
    for bad in [0.0, -1.0, f64::NAN] {
        let cfg = StageConfig {
            timestep: None,
            compensation: true,
            stiffness_scale: bad,
            gyro: gyro(),
            seed: 1,
            device_seed: 0,
        };
        assert!(Stage::load(&mjcf("piezo_stage"), cfg, 0.0).is_err());
    }
}
