//! Test-only crate: see `tests/import.rs`, which imports every FMU of `$FMU_DIR` with the
//! `fmi` crate (rust-fmi), a second importer independent of fmpy and of the FMI layer itself.
