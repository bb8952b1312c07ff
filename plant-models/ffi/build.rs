// The plant FMUs' shared object:
// - `-z nodelete`: importers dlclose() the FMU on every fmi2FreeInstance; Rust's std keeps
//   thread-local destructors pointing into the library, so it must stay mapped (as the
//   estimator FMUs' shared object does);
// - run path `$ORIGIN` (DT_RUNPATH, new dtags): libmujoco.so.3.17.0 is bundled next to it in
//   binaries/linux64/, so the FMU needs neither LD_LIBRARY_PATH nor the project's Python
//   environment.
fn main() {
    println!("cargo:rustc-cdylib-link-arg=-Wl,-z,nodelete");
    println!("cargo:rustc-cdylib-link-arg=-Wl,--enable-new-dtags");
    println!("cargo:rustc-cdylib-link-arg=-Wl,-rpath,$ORIGIN");
    println!("cargo:rerun-if-changed=build.rs");
}
