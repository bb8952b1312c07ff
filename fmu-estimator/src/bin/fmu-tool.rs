//! Build-time tool: writes the model descriptions generated from the variable tables and
//! stages FMU folders for packaging.
//!
//! ```text
//! fmu-tool md <dir>                 write <dir>/<Id>.xml for every registered FMU
//! fmu-tool stage <lib.so> <dir>     write <dir>/<Id>/{modelDescription.xml, binaries/linux64/<Id>.so}
//! fmu-tool list                     print "<Id> <GUID>" per FMU
//! fmu-tool amdm-lumped [c_lo c_hi f_dr [name=value ...]]
//!                                   the AMDM chain's lumped model (a_cir, b_cir, delay) as JSON,
//!                                   for the default components or overrides (f_hp=..., C_p=...)
//! ```
use std::path::Path;
use std::process::ExitCode;

use fmu_estimator::fmi2::md::write_descriptions;
use fmu_estimator::fmus::REGISTRY;

fn run() -> Result<(), String> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    match args.iter().map(String::as_str).collect::<Vec<_>>().as_slice() {
        ["md", dir] => {
            for p in write_descriptions(REGISTRY, Path::new(dir))? {
                println!("wrote {}", p.display());
            }
            Ok(())
        }
        ["stage", lib, dir] => {
            for e in REGISTRY {
                let root = Path::new(dir).join(e.id);
                let bin = root.join("binaries/linux64");
                std::fs::create_dir_all(&bin).map_err(|err| format!("{}: {err}", bin.display()))?;
                std::fs::create_dir_all(root.join("resources")).map_err(|err| err.to_string())?;
                std::fs::write(root.join("modelDescription.xml"), (e.model_description)()).map_err(|err| err.to_string())?;
                let so = bin.join(format!("{}.so", e.id));
                std::fs::copy(lib, &so).map_err(|err| format!("{lib} -> {}: {err}", so.display()))?;
                println!("staged {}", root.display());
            }
            Ok(())
        }
        ["amdm-lumped", rest @ ..] => amdm_lumped(rest),
        ["list"] => {
            for e in REGISTRY {
                println!("{} {}", e.id, (e.guid)());
            }
            Ok(())
        }
        _ => Err("usage: fmu-tool md <dir> | stage <lib.so> <dir> | list".into()),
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
