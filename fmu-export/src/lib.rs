//! The FMI 2.0 co-simulation export layer, written once and shared by every FMU of the
//! workspace. It knows nothing of MEMS: an FMU is a struct implementing [`Model`] (a variable
//! table and four calls) plus one [`Entry`] line in a registry; [`export_fmi2!`] turns a
//! registry into the complete set of FMI 2.0 functions of a shared object; [`stage`] lays out an
//! FMU folder for packaging.
//!
//! - [`fmi2`]: the C API, the call-sequence state machine, logging, the panic guard, FMU states
//!   and their checked serialisation, model-description generation;
//! - [`vars`]: the variable table and its builders;
//! - [`stage`]: FMU folders (model description, shared objects, resources) from a registry.
#![allow(non_snake_case)]

pub mod fmi2;
pub mod stage;

pub use fmi2::api::Entry;
pub use fmi2::model::{Context, DefaultExperiment, Model, StateInfo};
pub use fmi2::types::Status;
pub use fmi2::vars;
