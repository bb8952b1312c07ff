//! `cosim-runner`: the project's co-simulation master in Rust. It opens an SSP package
//! (`build/ssp/case_<a|b|c>.ssp`, written by `python/memscosim/ssp.py`), loads its FMUs (FMI 2.0 or
//! 3.0 co-simulation, per FMU, [`fmu::Fmu`]) with the `fmi` crate (rust-fmi), applies the package's parameter set and couples the FMUs with the
//! fixed-step algorithm of SPEC §2 ([`master::Algorithm::Spec`], the ordering of the fmpy
//! masters) or with fmpy.ssp's Jacobi loop ([`master::Algorithm::Jacobi`]). One description —
//! the package — drives this runner, fmpy's SSP support and the Python masters.
pub mod fmu;
pub mod master;
pub mod ssp;

pub use master::{run, Algorithm, Options, Run};
pub use ssp::Package;
