// The tool and its tests link plant-models and find libmujoco through a run path to the
// link folder of the set-up (MUJOCO_DYNAMIC_LINK_DIR, build/mujoco/). The FMU's shared object
// is linked by plant-models/ffi with an $ORIGIN run path instead and never sees this one.
fn main() {
    println!("cargo:rerun-if-env-changed=MUJOCO_DYNAMIC_LINK_DIR");
    if let Ok(dir) = std::env::var("MUJOCO_DYNAMIC_LINK_DIR") {
        println!("cargo:rustc-link-arg=-Wl,-rpath,{dir}");
    }
}
