//! Rotational parallel-plate capacitive sensor of the case-A micro-stage (dissertation §3.4.3,
//! Eq. 35–47, Table A.1/A.2; SPEC §4.2 and §4.5). Pure math: no FMI types, no allocation in the
//! evaluation functions.
//!
//! # Model
//!
//! A rotor element above the stator point `(w_X, w_Y)` sees the gap (Eq. 38; Y is the main axis)
//!
//! ```text
//! D(w_X, w_Y) = D_n − w_X·tan θ_Y + w_Y·tan θ_X
//! ```
//!
//! and the channel capacitance is the integral over the stator rectangle (Eq. 40)
//!
//! ```text
//! C(θ_X, θ_Y) = ∫_{w3}^{w4} ∫_{w1}^{w2} ε0·εr / D(w_X, w_Y) dw_X dw_Y
//! ```
//!
//! with the limits of SPEC §4.2 ([`Geometry::limits`]). Its closed form is Eq. 41–42; with
//! θ_X = 0 it reduces to Eq. 46, written here with the sign that equals the integral (SPEC §4.2):
//!
//! ```text
//! C(θ) = ε0·εr·(w4 − w3) / tan θ · ln[(D_n − w1·tan θ) / (D_n − w2·tan θ)]
//! ```
//!
//! The sensing readout is the transimpedance of the motion current (Eq. 43–45, 47):
//!
//! ```text
//! y = η·[∂C/∂θ_X, ∂C/∂θ_Y]·[ω_X, ω_Y]ᵀ   (dual axis)        y = η·∂C/∂θ·ω   (single axis)
//! ```
//!
//! and the off-axis rejection ratio (Eq. 56–57, SPEC §4.5) compares the two readouts
//! ([`off_axis_rejection`]).
//!
//! Outside the physical domain (D ≤ 0 anywhere on the electrode, or non-finite input) every
//! evaluation function returns NaN in all outputs.
//!
//! - [`geometry`]: the electrodes (Table A.1) and their integration limits;
//! - [`kernel`]: the normalised kernel of Eq. 40 in its numerically stable forms (below);
//! - [`closed_form`]: C and its derivatives, single- and dual-axis ([`capacitance_single_d2`],
//!   [`capacitance_dual`]);
//! - [`bank`]: the four channels of one axis at once by a fixed-degree series
//!   ([`SingleAxisBank`], the EKF's reference linearisation);
//! - [`fitted`]: C′, C″ of the channels from piecewise polynomials fitted once to the closed
//!   form ([`FittedBank`], the EKF's default linearisation);
//! - [`quadrature`]: the nested Gauss–Kronrod reference ([`capacitance_quadrature`]);
//! - [`off_axis`]: the off-axis rejection metric of Eq. 56–57.

pub mod bank;
pub mod closed_form;
pub mod fitted;
pub mod geometry;
pub mod kernel;
pub mod off_axis;
pub mod quadrature;

pub use bank::SingleAxisBank;
pub use closed_form::{capacitance_dual, capacitance_single, capacitance_single_d2};
pub use fitted::FittedBank;
pub use geometry::{CapGrad, Channel, Geometry, Limits};
pub use off_axis::off_axis_rejection;
pub use quadrature::capacitance_quadrature;

/// Electric constant ε0 \[F/m\] (CODATA 2018).
pub const EPS0: f64 = 8.8541878128e-12;

#[cfg(test)]
mod tests;
