//! Parallel-plate sensor of case A: the channels, the electrode geometry (Table A.1) and the
//! integration limits of each channel.

use super::EPS0;

/// The four sensing channels of one axis (Table A.1). Outer stators 1A, 2A are `S_A` wide,
/// inner stators 1B, 2B are `S_B` wide; 1A and 2B lie at negative w_X, 1B and 2A at positive.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Channel {
    Ch1A,
    Ch1B,
    Ch2A,
    Ch2B,
}

impl Channel {
    /// All channels, in the order the FMU reports them (1A, 1B, 2A, 2B).
    pub const ALL: [Channel; 4] = [Channel::Ch1A, Channel::Ch1B, Channel::Ch2A, Channel::Ch2B];

    /// "1A", "1B", "2A" or "2B".
    pub fn name(self) -> &'static str {
        match self {
            Channel::Ch1A => "1A",
            Channel::Ch1B => "1B",
            Channel::Ch2A => "2A",
            Channel::Ch2B => "2B",
        }
    }

    /// Position in [`Channel::ALL`].
    pub fn index(self) -> usize {
        match self {
            Channel::Ch1A => 0,
            Channel::Ch1B => 1,
            Channel::Ch2A => 2,
            Channel::Ch2B => 3,
        }
    }

    /// The mirror channel (1A ↔ 2A, 1B ↔ 2B): `C_mirror(θ_X, θ_Y) = C(θ_X, −θ_Y)`.
    pub fn mirror(self) -> Channel {
        match self {
            Channel::Ch1A => Channel::Ch2A,
            Channel::Ch1B => Channel::Ch2B,
            Channel::Ch2A => Channel::Ch1A,
            Channel::Ch2B => Channel::Ch1B,
        }
    }
}

/// Electrode dimensions (Table A.2), SI units \[m\]. `W` is the total width across the rotors,
/// `S_A`/`S_B` the outer/inner stator widths, `D_W` the distance between stators.
#[allow(non_snake_case)]
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Geometry {
    pub W: f64,
    pub S_A: f64,
    pub S_B: f64,
    pub D_W: f64,
    /// Relative permittivity of the gap (1 for air).
    pub eps_r: f64,
}

impl Default for Geometry {
    /// Table A.2: W = 2780 µm, S_A = 400 µm, S_B = 320 µm, D_W = 195 µm, εr = 1.
    fn default() -> Self {
        Geometry { W: 2780e-6, S_A: 400e-6, S_B: 320e-6, D_W: 195e-6, eps_r: 1.0 }
    }
}

/// Integration limits of Eq. 40: w_X ∈ [w1, w2] (main-axis lever arm), w_Y ∈ [w3, w4].
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Limits {
    pub w1: f64,
    pub w2: f64,
    pub w3: f64,
    pub w4: f64,
}

impl Limits {
    /// Stator area (w2 − w1)·(w4 − w3) \[m²\].
    pub fn area(&self) -> f64 {
        (self.w2 - self.w1) * (self.w4 - self.w3)
    }

    /// C at θ_X = θ_Y = 0: ε0·εr·A/D_n \[F\].
    pub fn nominal_capacitance(&self, d_n: f64, eps_r: f64) -> f64 {
        EPS0 * eps_r * self.area() / d_n
    }
}

impl Geometry {
    /// Integration limits of a channel (SPEC §4.2 table; the dump's garbled 2A row is replaced
    /// by the mirror image of 1A).
    pub fn limits(&self, ch: Channel) -> Limits {
        let h = 0.5 * self.W;
        let (w1, w2) = match ch {
            Channel::Ch1A => (-h, -h + self.S_A),
            Channel::Ch2B => (-h + self.S_A + self.D_W, -h + self.S_A + self.D_W + self.S_B),
            Channel::Ch1B => (h - self.S_A - self.D_W - self.S_B, h - self.S_A - self.D_W),
            Channel::Ch2A => (h - self.S_A, h),
        };
        Limits { w1, w2, w3: -0.5 * self.S_A, w4: 0.5 * self.S_A }
    }
}

/// Value and gradient of the capacitance: C \[F\], ∂C/∂θ_X and ∂C/∂θ_Y \[F/rad\].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CapGrad {
    pub c: f64,
    pub dc_dthx: f64,
    pub dc_dthy: f64,
}

impl CapGrad {
    pub(super) const NAN: CapGrad = CapGrad { c: f64::NAN, dc_dthx: f64::NAN, dc_dthy: f64::NAN };
}
