//! The FMI co-simulation export layer (FMI 2.0 and FMI 3.0), written once and shared by every FMU
//! of the workspace. It knows nothing of MEMS: an FMU is a struct implementing [`Model`] (a
//! variable table and four calls) plus one [`Entry`] line in a registry; [`export_fmi2!`] and
//! [`export_fmi3!`] turn a registry into the complete sets of FMI 2.0 and FMI 3.0 functions of a
//! shared object; [`stage`] lays out the FMU folders of both versions for packaging.
//!
//! - [`fmi2`]: the C API, the call-sequence state machine, logging, the panic guard, FMU states
//!   and their checked serialisation, model-description generation;
//! - [`vars`]: the variable table and its builders;
//! - [`fmi3`]: the FMI 3.0 rendering of the same variable tables: its model description (with
//!   the array outputs, [`vars::ArrayVar`]) and its C API over the 2.0 layer's bodies;
//! - [`stage`]: FMU folders (model description, shared objects, resources) from a registry.
#![allow(non_snake_case)]

pub mod fmi2;
pub mod fmi3;
pub mod stage;

pub use fmi2::api::Entry;

/// `fn variables()` of a [`Model`] impl: the table `$build()` makes, built once per process.
/// `fmu_export::variable_table!(MyModel, vars);` inside `impl Model for MyModel`.
#[macro_export]
macro_rules! variable_table {
    ($model:ty, $build:expr) => {
        fn variables() -> &'static [$crate::vars::Var<Self>] {
            static VARS: std::sync::OnceLock<Vec<$crate::vars::Var<$model>>> = std::sync::OnceLock::new();
            VARS.get_or_init($build)
        }
    };
}
/// `fn arrays()` of a [`Model`] impl (its FMI 3.0 array outputs, [`vars::ArrayVar`]): the list
/// `$build()` makes, built once per process. `fmu_export::array_table!(MyModel, arrays);`.
#[macro_export]
macro_rules! array_table {
    ($model:ty, $build:expr) => {
        fn arrays() -> &'static [$crate::vars::ArrayVar<Self>] {
            static ARRAYS: std::sync::OnceLock<Vec<$crate::vars::ArrayVar<$model>>> = std::sync::OnceLock::new();
            ARRAYS.get_or_init($build)
        }
    };
}
pub use fmi2::model::{Context, DefaultExperiment, Model, StateInfo};
pub use fmi2::types::Status;
pub use fmi2::vars;
