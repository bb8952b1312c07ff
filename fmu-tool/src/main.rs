//! The one build tool over every FMU of the workspace (the list comes from the registries,
//! [`fmu_tool::REGISTRIES`]).
//!
//! ```text
//! fmu-tool md <dir>                  write <dir>/<Id>.xml (FMI 2.0) and <dir>/fmi3/<Id>.xml (FMI 3.0) for every FMU
//! fmu-tool stage <out> --libdir <dir> [--mjcf <dir>] [--libmujoco <file>] [--only <crate>]
//!                                    write <out>/<Id>/{modelDescription.xml, binaries/linux64/
//!                                    <Id>.so (+ libmujoco for the plants), resources/<device>/}
//!                                    and the FMI 3.0 FMU <out>/fmi3/<Id>/ (binaries/x86_64-linux/)
//! fmu-tool list                      print "<Id> <GUID> <crate>" per FMU
//! fmu-tool devices                   print "<Id> <device>" per MJCF device folder an FMU carries
//! fmu-tool amdm-lumped [c_lo c_hi f_dr [name=value ...]]
//!                                    the AMDM chain's lumped model (a_cir, b_cir, delay) as JSON,
//!                                    for the default components or overrides (f_hp=..., C_p=...)
//! ```
use std::path::{Path, PathBuf};
use std::process::ExitCode;

use fmu_export::fmi2::md::write_descriptions;
use fmu_tool::{all, contents, REGISTRIES};

const USAGE: &str = "usage: fmu-tool md <dir> | stage <out> --libdir <dir> [--mjcf <dir>] [--libmujoco <file>] [--only <crate>] | list | devices | amdm-lumped [...]";

fn stage(args: &[&str]) -> Result<(), String> {
    let (out, rest) = args.split_first().ok_or(USAGE)?;
    let mut libdir: Option<PathBuf> = None;
    let mut mjcf = PathBuf::from("mjcf");
    let mut libmujoco: Option<PathBuf> = None;
    let mut only: Option<String> = None;
    let mut it = rest.iter();
    while let Some(flag) = it.next() {
        let value = it.next().ok_or_else(|| format!("{flag} needs a value"))?;
        match *flag {
            "--libdir" => libdir = Some(PathBuf::from(value)),
            "--mjcf" => mjcf = PathBuf::from(value),
            "--libmujoco" => libmujoco = Some(PathBuf::from(value)),
            "--only" => only = Some((*value).to_owned()),
            other => return Err(format!("unknown option {other}; {USAGE}")),
        }
    }
    let libdir = libdir.ok_or("stage needs --libdir (the folder of the built shared objects, target/release)")?;
    if let Some(o) = &only {
        if !REGISTRIES.iter().any(|r| r.crate_name == o) {
            return Err(format!(
                "--only {o}: no such registry (they are {:?})",
                REGISTRIES.iter().map(|r| r.crate_name).collect::<Vec<_>>()
            ));
        }
    }
    for (reg, e) in all().filter(|(r, _)| only.as_deref().is_none_or(|o| o == r.crate_name)) {
        let c = contents(reg, e, &libdir, &mjcf, libmujoco.as_deref())?;
        let root = fmu_export::stage::stage(e, Path::new(out), &c)?;
        println!("staged {}", root.display());
        let root = fmu_export::stage::stage_fmi3(e, &Path::new(out).join("fmi3"), &c)?;
        println!("staged {}", root.display());
    }
    Ok(())
}

fn run() -> Result<(), String> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    match args.iter().map(String::as_str).collect::<Vec<_>>().as_slice() {
        ["md", dir] => {
            for reg in REGISTRIES {
                for p in write_descriptions(reg.entries, Path::new(dir))? {
                    println!("wrote {}", p.display());
                }
                for p in fmu_export::fmi3::md::write_descriptions(reg.entries, &Path::new(dir).join("fmi3"))? {
                    println!("wrote {}", p.display());
                }
            }
            Ok(())
        }
        ["stage", rest @ ..] => stage(rest),
        ["amdm-lumped", rest @ ..] => amdm_lumped(rest),
        ["list"] => {
            for (reg, e) in all() {
                println!("{} {} {}", e.id, (e.guid)(), reg.crate_name);
            }
            Ok(())
        }
        ["devices"] => {
            for (reg, e) in all() {
                for d in (reg.devices)(e.id) {
                    println!("{} {d}", e.id);
                }
            }
            Ok(())
        }
        _ => Err(USAGE.into()),
    }
}

fn amdm_lumped(args: &[&str]) -> Result<(), String> {
    use fmu_estimator::sensing::amdm::{chain_delay, lumped_model, AmdmParams};
    let num = |s: &str| s.parse::<f64>().map_err(|e| format!("{s}: {e}"));
    let (c_lo, c_hi, f_dr, overrides) = match args {
        [] => (10e-12, 16e-12, 31.1e3, &[][..]),
        [a, b, f, rest @ ..] => (num(a)?, num(b)?, num(f)?, rest),
        _ => return Err("amdm-lumped takes c_lo c_hi f_dr [name=value ...]".into()),
    };
    let mut p = AmdmParams::default();
    for kv in overrides {
        let (k, v) = kv.split_once('=').ok_or(format!("{kv}: expected name=value"))?;
        let x = num(v)?;
        match k {
            "V_c0" => p.v_c0 = x,
            "f_c" => p.f_c = x,
            "R_f" => p.r_f = x,
            "C_p" => p.c_p = x,
            "a_d" => p.a_d = x,
            "b_d" => p.b_d = x,
            "f_hp" => p.f_hp = x,
            "n_hp" => p.n_hp = x as usize,
            "f_lp" => p.f_lp = x,
            "n_lp" => p.n_lp = x as usize,
            "lp_gain" => p.lp_gain = x,
            "v_offset" => p.v_offset = x,
            "f_internal" => p.f_internal = x,
            "hp_bypass" => p.hp_bypass = x != 0.0,
            _ => return Err(format!("unknown AMDM parameter {k}")),
        }
    }
    let m = lumped_model(&p, (c_lo, c_hi), f_dr)?;
    println!(
        "{{\"a_cir\": {:e}, \"b_cir\": {:?}, \"delay\": {:e}, \"group_delay\": {:e}, \"ripple_2f\": {:e}, \"line_gain\": {:?}}}",
        m.a_cir, m.b_cir, m.delay, chain_delay(&p, f_dr), m.ripple_2f, m.line_gain
    );
    Ok(())
}

fn main() -> ExitCode {
    match run() {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("fmu-tool: {e}");
            ExitCode::FAILURE
        }
    }
}
