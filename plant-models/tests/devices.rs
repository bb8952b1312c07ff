//! Fabricated devices (`device_seed`, SPEC §3.9) in the plants: seed 0 is the MJCF's design bit
//! for bit; another seed changes exactly the quantities of the design's tolerance table by the
//! drawn amounts, and MuJoCo integrates the changed model (a free ring-down has the device's
//! frequency and decay, not the design's).
use std::path::PathBuf;

use mems_core::device::Device;
use plant_models::gyro::GyroParams;
use plant_models::scanner::{Scanner, ScannerConfig};
use plant_models::stage::{Stage, StageConfig, JOINTS};

fn mjcf(device: &str) -> PathBuf {
    plant_models::repo_mjcf().join(device)
}

fn cfg(device_seed: i32) -> ScannerConfig {
    ScannerConfig {
        timestep: None,
        theta_start: 0.01,
        omega_start: 0.0,
        v_bias: 0.0,
        v_carrier: 0.0,
        t_noise: 0.0,
        seed: 7,
        device_seed,
    }
}

/// Frequency [Hz] and decay rate [1/s] of a free ring-down from upward zero crossings and the
/// peaks' envelope.
fn ring_down(s: &mut Scanner, periods: usize, f_guess: f64) -> (f64, f64) {
    let dt = 1.0 / (f_guess * 400.0);
    let n = (periods as f64 * 400.0) as usize;
    let (mut t, mut prev) = (0.0, s.theta());
    let (mut crossings, mut peaks) = (vec![], vec![]);
    let mut last = (prev, prev);
    for _ in 0..n {
        s.advance(t, dt, 0.0, 0.0).expect("steps");
        t += dt;
        let th = s.theta();
        if prev < 0.0 && th >= 0.0 {
            crossings.push(t - dt * th / (th - prev));
        }
        if last.1 > last.0 && last.1 > th {
            peaks.push((t - dt, last.1));
        }
        last = (last.1, th);
        prev = th;
    }
    let f = (crossings.len() - 1) as f64 / (crossings[crossings.len() - 1] - crossings[0]);
    let (p0, p1) = (peaks[1], peaks[peaks.len() - 1]);
    (f, (p0.1 / p1.1).ln() / (p1.0 - p0.0))
}

#[test]
fn scanner_device_zero_is_the_design_and_another_seed_is_its_drawn_device() {
    for device in ["scanner_ch4", "scanner_ch5"] {
        let design = Scanner::load(&mjcf(device), cfg(0)).expect("design");
        let d = Device::new(device, 0).expect("nominal");
        assert!(d.is_nominal());
        for seed in [1, 2, 3] {
            let fab = Scanner::load(&mjcf(device), cfg(seed)).expect("device");
            let dev = Device::new(device, seed).expect("device");
            assert_eq!(fab.dev.stiffness, dev.value("stiffness", design.dev.stiffness), "{device} {seed}");
            assert_eq!(fab.dev.damping, dev.value("damping", design.dev.damping));
            let rel = fab.dev.inertia / (design.dev.inertia * dev.value("inertia", 1.0)) - 1.0;
            assert!(rel.abs() < 1e-14, "{device} {seed}: inertia {rel:e}");
            assert_ne!(fab.dev.drive, design.dev.drive);
            // each drive term as its tolerances say
            for (i, (a, b)) in fab.dev.drive.terms().iter().zip(design.dev.drive.terms()).enumerate() {
                assert_eq!(a.amplitude, dev.value(&format!("drive_C[{i}]"), b.amplitude));
                assert_eq!(a.width, dev.value(&format!("drive_width[{i}]"), b.width));
                assert_eq!(a.center, dev.value(&format!("drive_center[{i}]"), b.center));
            }
            // the sensing comb of scanner_ch4 gains an asymmetry shoulder
            if let (Some(a), Some(b)) = (&fab.dev.sense, &design.dev.sense) {
                assert_eq!(a.terms().len(), b.terms().len() + 1);
                assert_eq!(a.terms()[0].center, dev.value("sense_center[0]", b.terms()[0].center));
            }
        }
    }
    let e = Scanner::load(&mjcf("scanner_ch4"), cfg(-2)).expect_err("negative seed");
    assert!(e.contains("device_seed = -2"), "{e}");
}

#[test]
fn mujoco_integrates_the_fabricated_mechanics() {
    // scanner_ch4 without bias: the free mode is the hinge's, sqrt(k/J) and b/(2J)
    let seed = 5;
    let mut design = Scanner::load(&mjcf("scanner_ch4"), cfg(0)).expect("design");
    let mut fab = Scanner::load(&mjcf("scanner_ch4"), cfg(seed)).expect("device");
    let expect = |s: &Scanner| {
        let (k, j, b) = (s.dev.stiffness, s.dev.inertia, s.dev.damping);
        let wd = (k / j - (b / (2.0 * j)).powi(2)).sqrt();
        (wd / std::f64::consts::TAU, b / (2.0 * j))
    };
    let (f0, _) = expect(&design);
    let (fd, sd) = expect(&fab);
    assert!((fd / f0 - 1.0).abs() > 1e-3, "the device's frequency must differ from the design's ({fd} vs {f0})");
    let (f_meas, s_meas) = ring_down(&mut fab, 40, fd);
    assert!((f_meas / fd - 1.0).abs() < 2e-4, "device ring-down {f_meas} Hz, its mechanics say {fd} Hz");
    assert!((s_meas / sd - 1.0).abs() < 2e-2, "device decay {s_meas}/s, its mechanics say {sd}/s");
    let (f_design, _) = ring_down(&mut design, 40, f0);
    assert!((f_design / f0 - 1.0).abs() < 2e-4);
}

fn gyro() -> GyroParams {
    GyroParams {
        rate: 7994.0,
        phase: 37e-6,
        sf: [1.0, 1.0, 1.0],
        sf_tc: -4.2414e-3,
        cross: [[0.0; 3]; 3],
        bias: [0.0; 3],
        bias_tc: 0.0,
        noise: 0.0,
        full_scale: 0.0,
        lsb: 0.0,
    }
}

#[test]
fn stage_device_draws_each_joint_and_the_pzt_constants() {
    let c = |device_seed| StageConfig {
        timestep: None,
        compensation: true,
        stiffness_scale: 1.0,
        gyro: gyro(),
        seed: 1,
        device_seed,
    };
    let design = Stage::load(&mjcf("piezo_stage"), c(0), 0.0).expect("design");
    let fab = Stage::load(&mjcf("piezo_stage"), c(9), 0.0).expect("device");
    let dev = Device::new("piezo_stage", 9).expect("device");
    for (i, name) in JOINTS.iter().enumerate() {
        assert_eq!(fab.dev.stiffness[i], dev.value(&format!("stiffness.{name}"), design.dev.stiffness[i]), "{name}");
        assert_eq!(fab.dev.damping[i], dev.value(&format!("damping.{name}"), design.dev.damping[i]), "{name}");
        let rel = fab.dev.inertia[i] / (design.dev.inertia[i] * dev.value("inertia", 1.0)) - 1.0;
        assert!(rel.abs() < 1e-12, "{name}: inertia {rel:e}");
    }
    assert_eq!(fab.dev.gain, dev.value("pzt_gain", design.dev.gain));
    assert_eq!(fab.dev.misalignment, dev.value("pzt_misalignment", design.dev.misalignment));
    assert_eq!(fab.dev.mismatch, dev.value("pzt_gain_mismatch", design.dev.mismatch));
    assert_ne!(fab.dev.b_c(), design.dev.b_c());
    // the main tilt mode moved by its stiffness and inertia draws
    let (w_fab, w_design) = (fab.dev.modes()[4].0, design.dev.modes()[4].0);
    let want = w_design * (dev.value("stiffness.ry", 1.0) / dev.value("inertia", 1.0)).sqrt();
    assert!((w_fab / want - 1.0).abs() < 1e-12, "{w_fab} vs {want}");
}
