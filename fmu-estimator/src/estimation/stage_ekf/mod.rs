//! EKF of the case-A micro-stage tilt (SPEC §4.1–4.3; dissertation §3.4.2–3.4.4, Eq. 31–34,
//! 48–53, Fig. 3.8). Pure math, static sizes, no allocation per step.
//!
//! - [`process`]: the tilt dynamics and their exact discretisation ([`zoh`], [`StageModel`]);
//! - [`sensor`]: the parallel-plate channels as the filter models them (C′, C″ from the table
//!   fitted once, [`Linearisation`]) and the sequential Joseph-form update ([`StageSensor`]);
//! - [`information`]: the same joint update in information form ([`UpdateForm::Information`],
//!   the default);
//! - here: the filter ([`StageEkf`]), one sample as below.
//!
//! # One sample (what [`StageEkf::step`] does)
//!
//! Sample k at time t_k uses the measurement y(t_k) and the drive u(t_k), held until t_{k+1}:
//!
//! ```text
//! x̂⁻(t_k) ──update with y(t_k)──► x̂⁺(t_k) ──predict with u(t_k) over Ts──► x̂⁻(t_{k+1})
//! ```
//!
//! so a step's output is the estimate at the *next* sample instant given every measurement up
//! to now: exactly what a co-simulation output "at t + h" means (see the StageEstimator FMU).
//! The dissertation's Eq. 48 writes the same recursion with the prediction first.
// `!(x > 0.0)` is the NaN-rejecting comparison on purpose
#![allow(clippy::neg_cmp_op_on_partial_ord)]

use serde::{Deserialize, Serialize};

use super::{check_estimate, EkfError};

pub mod information;
pub mod process;
pub mod sensor;

pub use process::{zoh, zoh_closed_form, StageModel, StageParams, Zoh};
pub use sensor::{ChannelModel, Jacobian, Linearisation, StageSensor, UpdateForm, UpdateInfo};

pub use crate::estimation::Estimate;

/// Labels of the four channels in the order of [`Channel::ALL`](crate::sensing::parallel_plate::Channel::ALL) (for error messages).
pub const CHANNEL_LABELS: [&str; 4] = ["channel 1A", "channel 1B", "channel 2A", "channel 2B"];

/// The stage EKF: process model and measurement model; no state of its own.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct StageEkf {
    pub model: StageModel,
    pub sensor: StageSensor,
}

impl StageEkf {
    pub fn new(model: StageModel, sensor: StageSensor) -> Self {
        StageEkf { model, sensor }
    }

    /// One sample (module docs): update the a-priori estimate at t_k with y(t_k), then predict
    /// to t_{k+1} with u(t_k). Returns x̂⁻(t_{k+1}), P⁻(t_{k+1}) and what the update did. An
    /// error leaves nothing changed (the input is borrowed, the result is a new value).
    #[inline]
    pub fn step(&self, prior: &Estimate, u: f64, y: &[f64; 4]) -> Result<(Estimate, UpdateInfo), EkfError> {
        let (post, info) = self.sensor.update(prior, y)?;
        let next = self.model.predict(&post, u);
        check_estimate(&next, "the prediction")?;
        Ok((next, info))
    }
}

#[cfg(test)]
#[allow(clippy::needless_range_loop)] // index loops over parallel records read like the math
mod tests;
