//! Fabricated devices (`device_seed`, SPEC §3.9) in the circuit FMUs: seed 0 leaves the
//! parameters as given (bit for bit); another seed gives the electrodes of the same device as the
//! plant's MJCF drawn with that seed (`mems_core::device::Device::gaussian_sum`, which the
//! plants use), read here from the repository's MJCF files.
use fmu_estimator::fmus::amdm_circuit::ProfileParams;
use fmu_estimator::fmus::comb_sensor::CombSensor;
use fmu_estimator::fmus::parallel_plate_sensor::ParallelPlateSensor;
use fmu_export::fmi2::model::{Adapter, Phase, Slave};
use fmu_export::vars::value_reference;
use fmu_export::{Context, Model};
use mems_core::device::Device;
use mems_core::profile::{CapacitanceProfile, GaussianTerm};

/// `<numeric name="{name}" data="…"/>` of a device's MJCF.
fn numeric(device: &str, name: &str) -> Vec<f64> {
    let path = format!("{}/../mjcf/{device}/{device}.xml", env!("CARGO_MANIFEST_DIR"));
    let text = std::fs::read_to_string(&path).expect("MJCF");
    let tag = format!("<numeric name=\"{name}\" data=\"");
    let at = text.find(&tag).unwrap_or_else(|| panic!("{name} in {path}")) + tag.len();
    text[at..].split('"').next().expect("data").split_whitespace().map(|x| x.parse().expect("number")).collect()
}

fn slave<M: Model>(reals: &[(&str, f64)], ints: &[(&str, i32)]) -> Box<dyn Slave> {
    let ctx = Context { instance_name: "t".into(), resource_dir: None };
    let mut s = Adapter::<M>::create(&ctx).expect("create");
    for (name, x) in reals {
        let (_, vr) = value_reference(M::variables(), name).expect(name);
        s.set_real(Phase::Setup, &[vr], &[*x]).expect(name);
    }
    for (name, x) in ints {
        let (_, vr) = value_reference(M::variables(), name).expect(name);
        s.set_integer(Phase::Setup, &[vr], &[*x]).expect(name);
    }
    s.initialize().expect("init");
    s
}

/// An output after the inputs set (the layer calls `calculate` before a get after a set).
fn get<M: Model>(s: &mut dyn Slave, name: &str) -> f64 {
    s.calculate().expect("calculate");
    let (_, vr) = value_reference(M::variables(), name).expect(name);
    let mut out = [0.0];
    s.get_real(&[vr], &mut out).expect(name);
    out[0]
}

fn set<M: Model>(s: &mut dyn Slave, name: &str, x: f64) {
    let (_, vr) = value_reference(M::variables(), name).expect(name);
    s.set_real(Phase::Running, &[vr], &[x]).expect(name);
}

#[test]
fn comb_sensor_is_the_plants_sensing_comb_of_the_same_seed() {
    let (c, w, center, cb) = (
        numeric("scanner_ch4", "sense_C"),
        numeric("scanner_ch4", "sense_width"),
        numeric("scanner_ch4", "sense_center"),
        numeric("scanner_ch4", "sense_Cb"),
    );
    let reals =
        [("C0", c[0]), ("theta0", w[0]), ("theta_th", center[0]), ("Cb", cb[0]), ("noise_sigma", 0.0), ("k_ft", 1e-8)];
    for seed in [0, 1, 4, 11] {
        let mut s = slave::<CombSensor>(&reals, &[("device_seed", seed), ("adc_bits", 0)]);
        let dev = Device::new("scanner_ch4", seed).expect("device");
        let design = GaussianTerm { amplitude: c[0], center: center[0], width: w[0] };
        let plant = dev.gaussian_sum("sense", &[design], cb[0]).expect("profile");
        for th in [-0.08, -0.01, 0.0, 0.0037, 0.02, 0.09] {
            set::<CombSensor>(s.as_mut(), "theta", th);
            let got = get::<CombSensor>(s.as_mut(), "C_s");
            assert!(
                (got / plant.capacitance(th) - 1.0).abs() < 1e-15,
                "seed {seed}, theta {th}: {got:e} vs {:e}",
                plant.capacitance(th)
            );
        }
        // the feedthrough is the device's
        set::<CombSensor>(s.as_mut(), "omega", 0.0);
        set::<CombSensor>(s.as_mut(), "dv_drive", 1e5);
        let y = get::<CombSensor>(s.as_mut(), "y_cap");
        assert_eq!(y, dev.value("sense_k_ft", 1e-8) * 1e5, "seed {seed}");
        if seed == 0 {
            assert_eq!(y, 1e-8 * 1e5);
        }
    }
}

#[test]
fn amdm_profile_is_the_plants_drive_electrodes_of_the_same_seed() {
    let (c, w, cb) =
        (numeric("scanner_ch5", "drive_C"), numeric("scanner_ch5", "drive_width"), numeric("scanner_ch5", "drive_Cb"));
    // the circuit's C0/theta0 is the broad term (MJCF term 1), C1/theta1 the narrow one (term 0)
    assert!(w[1] > w[0]);
    let params =
        ProfileParams { kind: 1, c0: c[1], theta0: w[1], c1: c[0], theta1: w[0], cb: cb[0], a_s: 0.0, b_s: 0.0 };
    let design = [
        GaussianTerm { amplitude: c[0], center: 0.0, width: w[0] },
        GaussianTerm { amplitude: c[1], center: 0.0, width: w[1] },
    ];
    for seed in [0, 2, 3, 17] {
        let dev = Device::new("scanner_ch5", seed).expect("device");
        let circuit = params.device_profile(&dev).expect("circuit");
        let plant = dev.gaussian_sum("drive", &design, cb[0]).expect("plant");
        for th in [-0.1, -0.02, 0.0, 0.01, 0.05] {
            let (a, b) = (circuit.eval(th), (plant.capacitance(th), plant.slope(th)));
            assert!(
                (a.0 / b.0 - 1.0).abs() < 1e-15 && (a.1 - b.1).abs() <= 1e-14 * b.1.abs().max(1e-12),
                "seed {seed} theta {th}: {a:?} vs {b:?}"
            );
        }
        if seed == 0 {
            assert_eq!(circuit, params.profile().expect("design"));
            assert!(matches!(circuit, CapacitanceProfile::Sum(_)));
        }
    }
}

#[test]
fn parallel_plate_channels_take_their_own_gap_gain_and_feedthrough() {
    let reals = [("eta", -2.4e7), ("k_ft", 2e-8), ("noise_sigma", 0.0), ("D_n", 19.2e-6)];
    let mut design = slave::<ParallelPlateSensor>(&reals, &[("device_seed", 0), ("adc_bits", 0)]);
    let mut fab = slave::<ParallelPlateSensor>(&reals, &[("device_seed", 6), ("adc_bits", 0)]);
    let dev = Device::new("piezo_stage", 6).expect("device");
    let chans = ["1A", "1B", "2A", "2B"];
    // feedthrough alone (no motion)
    for s in [design.as_mut(), fab.as_mut()] {
        set::<ParallelPlateSensor>(s, "du_drive", 1e4);
    }
    for ch in chans {
        let y = |s: &mut dyn Slave| get::<ParallelPlateSensor>(s, &format!("y_{ch}"));
        assert_eq!(y(design.as_mut()), 2e-8 * 1e4);
        assert_eq!(y(fab.as_mut()), dev.value(&format!("k_ft.{ch}"), 2e-8) * 1e4, "{ch}");
    }
    // at rest each channel's capacitance is eps0*A/(D_n + its gap offset): the ratio to the design's
    for ch in chans {
        let c = |s: &mut dyn Slave| get::<ParallelPlateSensor>(s, &format!("C_{ch}"));
        let gap = dev.value(&format!("gap.{ch}"), 19.2e-6);
        let ratio = c(fab.as_mut()) / c(design.as_mut());
        assert!((ratio - 19.2e-6 / gap).abs() < 1e-12, "{ch}: {ratio} vs {}", 19.2e-6 / gap);
    }
    // the motion signal scales with each channel's gain (same tilt rate, same angle)
    for s in [design.as_mut(), fab.as_mut()] {
        set::<ParallelPlateSensor>(s, "du_drive", 0.0);
        set::<ParallelPlateSensor>(s, "theta_y", 1e-4);
        set::<ParallelPlateSensor>(s, "omega_y", 5.0);
    }
    // the rotational sensitivity of a plate pair goes with 1/D² at small angles
    for ch in chans {
        let y1 = get::<ParallelPlateSensor>(fab.as_mut(), &format!("y_{ch}"));
        let y0 = get::<ParallelPlateSensor>(design.as_mut(), &format!("y_{ch}"));
        let gap = dev.value(&format!("gap.{ch}"), 19.2e-6);
        let want = dev.value(&format!("eta.{ch}"), 1.0) * (19.2e-6 / gap).powi(2);
        assert!((y1 / y0 / want - 1.0).abs() < 2e-3, "{ch}: {} vs {want}", y1 / y0);
    }
}
