//! Every FMU registry of the workspace, in one list: the tool's commands and the drift tests
//! iterate over it, so no FMU list is ever kept by hand.
use std::path::Path;

use fmu_export::stage::Contents;
use fmu_export::Entry;

/// A registry and how its FMUs are packaged.
pub struct Registry {
    /// The crate that defines the FMUs.
    pub crate_name: &'static str,
    /// The file name of the shared object that exports it (`cargo build --release` output).
    pub library: &'static str,
    pub entries: &'static [Entry],
    /// The device folders (under `mjcf/`) an FMU reads from its `resources/`.
    pub devices: fn(&str) -> &'static [&'static str],
    /// The FMUs load libmujoco from their own binaries folder.
    pub bundles_mujoco: bool,
}

fn no_devices(_: &str) -> &'static [&'static str] {
    &[]
}

/// The registries: the sensing circuits, estimators and the drive (`fmu-estimator`), and the
/// MuJoCo plants (`plant-models`).
pub const REGISTRIES: &[Registry] = &[
    Registry {
        crate_name: "fmu-estimator",
        library: "libfmu_estimator_ffi.so",
        entries: fmu_estimator::fmus::REGISTRY,
        devices: no_devices,
        bundles_mujoco: false,
    },
    Registry {
        crate_name: "plant-models",
        library: "libplant_models_ffi.so",
        entries: plant_models::fmus::REGISTRY,
        devices: plant_models::fmus::devices,
        bundles_mujoco: true,
    },
];

/// Every FMU of every registry, with its registry.
pub fn all() -> impl Iterator<Item = (&'static Registry, &'static Entry)> {
    REGISTRIES.iter().flat_map(|r| r.entries.iter().map(move |e| (r, e)))
}

/// What the FMU folder of `entry` holds: the registry's shared object from `libdir`, libmujoco
/// if it bundles it, its device folders from `mjcf`.
pub fn contents(
    reg: &Registry,
    entry: &Entry,
    libdir: &Path,
    mjcf: &Path,
    libmujoco: Option<&Path>,
) -> Result<Contents, String> {
    let mut c = Contents { library: libdir.join(reg.library), ..Contents::default() };
    if reg.bundles_mujoco {
        c.bundled.push(
            libmujoco
                .ok_or_else(|| format!("{}: --libmujoco is needed (it carries libmujoco)", entry.id))?
                .to_path_buf(),
        );
    }
    for d in (reg.devices)(entry.id) {
        c.resources.push((mjcf.join(d), (*d).to_owned()));
    }
    Ok(c)
}
