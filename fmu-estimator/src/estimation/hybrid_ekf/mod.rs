//! Hybrid EKF of case B: continuous capacitive sensing fused with intermittent threshold-crossing
//! angle measurements (dissertation §4.3, Eq. 66–71, Table 4.1; SPEC §5.1–5.4). Pure math, static
//! sizes, no allocation per step.
//!
//! - [`process`]: the tilt dynamics and their discretisation ([`ProcessModel`]);
//! - [`sensor`]: the comb sensor as the filter models it ([`CombSensorModel`]): the y_cap row,
//!   pseudo-linear (Table 4.1) or the full Jacobian ([`Jacobian`]), and the angle a detection
//!   measures;
//! - [`update`]: one sample of Table 4.1 ([`ThresholdModel`]) and the offline reference filter
//!   told every crossing in advance ([`filter_offline`]);
//! - [`late_fusion`]: the streaming filter with the DOG detector, fusing late detections at their
//!   crossing instant by re-filtering ([`HybridEkf`]);
//! - `hot`: the fast path of the common sample (the Gaussian profile, a finite y_cap, no
//!   crossing): the same filter in scalars, within 1e-12 relative of the general step.
//!
//! # What the tests find on synthetic power-cut-off records (80 ms free decay from 0.15 rad)
//!
//! With the model known to the filter, fusing the DOG detections changes θ RMSE by 0–1 % (at σ_n
//! and 10·σ_n, either discretisation): their angle error (2.8 mrad rms at σ_n, mostly the bias
//! described in [`super::dog`]) is several times the plain EKF's own θ error (0.24 mrad with
//! `ExactLinear`, 0.52 mrad with Eq. 70), so the optimal gain all but ignores them. With accurate
//! crossings (the true instants, sub-sample fusion) HYB gains 7–19 % at σ_n and 14–43 % at
//! 10·σ_n overall, 60–86 % in the 50 samples after each crossing. Forward Euler costs 2–7× in θ
//! RMSE against `ExactLinear` on the same data.
//!
//! # Errors
//!
//! Constructors return `Err(String)` naming the value. A step returns [`EkfError`](super::EkfError)
//! and then changes nothing: an invalid input (non-finite drive, infinite y_cap) is refused
//! before anything is computed; a numerical failure (innovation variance, non-finite or
//! non-positive-definite covariance) takes the detector's push of the sample back
//! ([`HybridEkf::step`] is transactional).

mod hot;
pub mod late_fusion;
pub mod process;
pub mod sensor;
pub mod update;

pub use late_fusion::{Counters, HybridEkf, StepOutput};
pub use process::{Discretisation, ProcessModel, ScannerProcessParams};
pub use sensor::CombSensorModel;
pub use update::{filter_offline, CrossingFusion, CrossingModel, ThresholdModel, UpdateInfo};

pub use crate::estimation::{Estimate, Jacobian};

#[cfg(test)]
mod tests;
