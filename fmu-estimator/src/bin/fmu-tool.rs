//! Build-time tool: writes the model descriptions generated from the variable tables and
//! stages FMU folders for packaging.
//!
//! ```text
//! fmu-tool md <dir>                 write <dir>/<Id>.xml for every registered FMU
//! fmu-tool stage <lib.so> <dir>     write <dir>/<Id>/{modelDescription.xml, binaries/linux64/<Id>.so}
//! fmu-tool list                     print "<Id> <GUID>" per FMU
//! ```
use std::path::Path;
use std::process::ExitCode;

use fmu_estimator::fmus::REGISTRY;

fn run() -> Result<(), String> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    match args.iter().map(String::as_str).collect::<Vec<_>>().as_slice() {
        ["md", dir] => {
            std::fs::create_dir_all(dir).map_err(|e| format!("{dir}: {e}"))?;
            for e in REGISTRY {
                let p = Path::new(dir).join(format!("{}.xml", e.id));
                std::fs::write(&p, (e.model_description)()).map_err(|err| format!("{}: {err}", p.display()))?;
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
        ["list"] => {
            for e in REGISTRY {
                println!("{} {}", e.id, (e.guid)());
            }
            Ok(())
        }
        _ => Err("usage: fmu-tool md <dir> | stage <lib.so> <dir> | list".into()),
    }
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
