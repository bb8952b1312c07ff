//! FMU folders for packaging: `<out>/<Id>/modelDescription.xml` (generated from the variable
//! table), `binaries/<platform>/<Id>.so` (the shared object that exports the registry) with the
//! libraries it loads from its `$ORIGIN`, `resources/` with the folders the model reads at run
//! time, and `documentation/description.md` (the FMU's documentation file). The zip and the
//! HTML page are `scripts/package_fmus.py`'s.
use std::path::{Path, PathBuf};

use crate::Entry;

/// The platform folder of the binaries (a parameter of the staging, so that others can add
/// win64/darwin64 builds; this toolchain builds linux64 only).
pub const PLATFORM: &str = "linux64";

/// What one FMU folder holds besides its model description.
#[derive(Clone, Debug, Default)]
pub struct Contents {
    /// The shared object that exports the FMU's registry (copied as `<Id>.so`).
    pub library: PathBuf,
    /// Libraries the shared object loads from its own folder (a link is resolved to its real
    /// file, copied under the real file's name: the name the loader asks for, its SONAME).
    pub bundled: Vec<PathBuf>,
    /// `(source folder, name)`: copied to `resources/<name>/` (files only, in name order).
    pub resources: Vec<(PathBuf, String)>,
}

fn copy_dir(src: &Path, dst: &Path) -> Result<(), String> {
    std::fs::create_dir_all(dst).map_err(|e| format!("{}: {e}", dst.display()))?;
    let mut entries: Vec<_> =
        std::fs::read_dir(src).map_err(|e| format!("{}: {e}", src.display()))?.filter_map(Result::ok).collect();
    entries.sort_by_key(|e| e.file_name());
    for e in entries {
        let p = e.path();
        if p.is_file() {
            std::fs::copy(&p, dst.join(e.file_name())).map_err(|err| format!("{}: {err}", p.display()))?;
        }
    }
    Ok(())
}

/// The FMI 3.0 platform tuple of the binaries (FMI 3.0 §2.5.1.1: `<arch>-<sys>`).
pub const PLATFORM_FMI3: &str = "x86_64-linux";

/// Writes `<out>/<Id>/` for `entry`, the FMI 2.0 FMU; returns the folder. An existing folder is
/// replaced.
pub fn stage(entry: &Entry, out: &Path, contents: &Contents) -> Result<PathBuf, String> {
    stage_as(entry, out, contents, PLATFORM, &(entry.model_description)())
}

/// Writes `<out>/<Id>/` for `entry`, the FMI 3.0 FMU: the same shared object (it exports both
/// versions' functions), resources and documentation file, the FMI 3.0 model description and
/// platform folder.
pub fn stage_fmi3(entry: &Entry, out: &Path, contents: &Contents) -> Result<PathBuf, String> {
    stage_as(entry, out, contents, PLATFORM_FMI3, &(entry.model_description_fmi3)())
}

fn stage_as(entry: &Entry, out: &Path, contents: &Contents, platform: &str, md: &str) -> Result<PathBuf, String> {
    let root = out.join(entry.id);
    let _ = std::fs::remove_dir_all(&root);
    let bin = root.join("binaries").join(platform);
    std::fs::create_dir_all(&bin).map_err(|e| format!("{}: {e}", bin.display()))?;
    std::fs::create_dir_all(root.join("resources")).map_err(|e| format!("{}: {e}", root.display()))?;
    std::fs::write(root.join("modelDescription.xml"), md).map_err(|e| e.to_string())?;
    std::fs::create_dir_all(root.join("documentation")).map_err(|e| format!("{}: {e}", root.display()))?;
    std::fs::write(root.join("documentation").join("description.md"), entry.documentation)
        .map_err(|e| e.to_string())?;
    let so = bin.join(format!("{}.so", entry.id));
    std::fs::copy(&contents.library, &so)
        .map_err(|e| format!("{} -> {}: {e}", contents.library.display(), so.display()))?;
    for lib in &contents.bundled {
        let real = std::fs::canonicalize(lib).map_err(|e| format!("{}: {e}", lib.display()))?;
        let name = real.file_name().ok_or_else(|| format!("{}: no file name", real.display()))?;
        std::fs::copy(&real, bin.join(name)).map_err(|e| format!("{} -> {}: {e}", real.display(), bin.display()))?;
    }
    for (src, name) in &contents.resources {
        copy_dir(src, &root.join("resources").join(name))?;
    }
    Ok(root)
}
