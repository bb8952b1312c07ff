// fmpy (and other importers) dlclose() the FMU on every fmi2FreeInstance. Rust's std registers
// thread-local destructors and keeps pointers into the library; unloading it while they exist
// crashes the host later. `-z nodelete` keeps the object mapped after dlclose: the next dlopen
// finds it already loaded, and all state stays per instance (the layer has no globals).
fn main() {
    println!("cargo:rustc-cdylib-link-arg=-Wl,-z,nodelete");
    println!("cargo:rerun-if-changed=build.rs");
}
