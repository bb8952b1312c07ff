//! PiezoStagePlant through the FMU layer (`fmu_export`'s Adapter, the repository's MJCF as the
//! resources): with the drive amplifier off (its defaults) the plant is bit for bit the one
//! before the amplifier existed (a record written by that build, `data/piezo_stage_record.txt`).
use std::path::PathBuf;

use fmu_export::fmi2::model::{Adapter, Phase, Slave};
use fmu_export::vars::{value_reference, BaseType};
use fmu_export::{Context, Model};
use plant_models::fmus::PiezoStagePlant;

type M = PiezoStagePlant;

const OUTS: [&str; 9] = ["theta_x", "theta_y", "omega_x", "omega_y", "z", "v_z", "gyro_x", "gyro_y", "gyro_z"];

fn record_path() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests").join("data").join("piezo_stage_record.txt")
}

fn slave(reals: &[(&str, f64)], ints: &[(&str, i32)], bools: &[(&str, bool)]) -> Result<Box<dyn Slave>, String> {
    let ctx = Context { instance_name: "t".into(), resource_dir: Some(plant_models::repo_mjcf()) };
    let mut s = Adapter::<M>::create(&ctx)?;
    for (n, x) in reals {
        let (_, vr) = value_reference(M::variables(), n).ok_or(format!("no {n}"))?;
        s.set_real(Phase::Setup, &[vr], &[*x])?;
    }
    for (n, x) in ints {
        let (_, vr) = value_reference(M::variables(), n).ok_or(format!("no {n}"))?;
        s.set_integer(Phase::Setup, &[vr], &[*x])?;
    }
    for (n, x) in bools {
        let (_, vr) = value_reference(M::variables(), n).ok_or(format!("no {n}"))?;
        s.set_boolean(Phase::Setup, &[vr], &[*x as i32])?;
    }
    s.initialize()?;
    Ok(s)
}

fn real(s: &dyn Slave, n: &str) -> f64 {
    let (t, vr) = value_reference(M::variables(), n).expect("variable");
    assert_eq!(t, BaseType::Real);
    let mut y = [0.0];
    s.get_real(&[vr], &mut y).expect("get");
    y[0]
}

fn set(s: &mut dyn Slave, n: &str, x: f64) {
    let (_, vr) = value_reference(M::variables(), n).expect("variable");
    s.set_real(Phase::Running, &[vr], &[x]).expect("set");
}

/// The recorded runs: settings, then per step the inputs (three drives, one of them at times
/// -0.0, and the temperature), steps of three lengths (1.6 us, whole substeps; 1 us and 3.3 us,
/// a shortened last substep), every output as its bits after each step.
fn recorded_runs() -> Vec<Vec<[u64; 9]>> {
    type Setting = (Vec<(&'static str, f64)>, Vec<(&'static str, i32)>, Vec<(&'static str, bool)>);
    let settings: [Setting; 2] = [
        (vec![], vec![], vec![]),
        (
            vec![("stiffness_scale", 1.07), ("gyro_noise", 3e-3)],
            vec![("seed", 5), ("device_seed", 3)],
            vec![("offaxis_compensation", false)],
        ),
    ];
    let mut runs = Vec::new();
    for (reals, ints, bools) in settings {
        let mut s = slave(&reals, &ints, &bools).expect("init");
        let mut t = 0.0;
        let mut rows = Vec::new();
        for k in 0..600 {
            let h = [1.6e-6, 1e-6, 3.3e-6][k % 3];
            let w = 2.0 * std::f64::consts::PI * 1700.0;
            set(s.as_mut(), "u_tilt_y", 2.0 * (w * t).sin());
            set(s.as_mut(), "u_tilt_x", if k % 7 == 0 { -0.0 } else { 0.3 * (0.37 * w * t).cos() });
            set(s.as_mut(), "u_z", if k < 300 { 0.0 } else { -1.5 });
            set(s.as_mut(), "temperature", 22.9 + 1e-3 * k as f64);
            s.do_step(t, h, 1).expect("step");
            t += h;
            rows.push(OUTS.map(|o| real(s.as_ref(), o).to_bits()));
        }
        runs.push(rows);
    }
    runs
}

fn write_record(runs: &[Vec<[u64; 9]>]) -> String {
    let mut text = String::from("# PiezoStagePlant outputs (bits, hex) of tests/stage_amplifier.rs's recorded_runs\n");
    for (i, rows) in runs.iter().enumerate() {
        text.push_str(&format!("run {i}\n"));
        for r in rows {
            let line: Vec<String> = r.iter().map(|b| format!("{b:016x}")).collect();
            text.push_str(&line.join(" "));
            text.push('\n');
        }
    }
    text
}

/// Set `WRITE_STAGE_RECORD=1` to write the record (done once, by the build before the amplifier).
#[test]
fn the_plant_with_its_defaults_is_bit_for_bit_the_recorded_one() {
    let got = write_record(&recorded_runs());
    if std::env::var("WRITE_STAGE_RECORD").is_ok_and(|v| v == "1") {
        std::fs::create_dir_all(record_path().parent().expect("dir")).expect("mkdir");
        std::fs::write(record_path(), &got).expect("write record");
    }
    let want = std::fs::read_to_string(record_path()).expect("the record");
    if let Some((i, (a, b))) = got.lines().zip(want.lines()).enumerate().find(|(_, (a, b))| a != b) {
        panic!("line {i} of the record differs:\n got  {a}\n want {b}");
    }
    assert_eq!(got.lines().count(), want.lines().count());
}
