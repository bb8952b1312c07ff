//! Fabricated devices (SPEC §3.9): one device drawn from the fabrication tolerances of a design.
//!
//! A fabricated device differs from its design by its tolerances. Every plant FMU and circuit FMU
//! takes `device_seed` (0 = the nominal design, the values as given); any other seed draws one
//! device: each quantity of the device's [`Tolerance`] table gets its own standard-normal number
//! `z(seed, key)` (truncated at ±3), and
//!
//! ```text
//! relative tolerance σ:  value = design·(1 + σ·z)
//! absolute tolerance σ:  value = design + σ·z
//! ```
//!
//! `z` depends only on the seed and the quantity's key (a SplitMix64 stream seeded by the FNV-1a
//! hash of both), never on the order in which an FMU asks: the plant and the circuit of one case
//! that both carry a part of the device (the sensing comb's torque in the plant and its readout in
//! the circuit) draw the same numbers for the same seed. The tables are here, in one place, and
//! each device's README (`mjcf/<device>/README.md`) lists them with their sources; a test checks
//! that the two agree.
//!
//! Keys name the quantity as the device's MJCF does (`drive_C[1]`, `stiffness.ry`) or, for parts
//! that only a circuit carries, as the circuit's parameter does per channel (`gap.1A`).

use crate::profile::{GaussianSum, GaussianTerm};

/// How a quantity spreads over fabricated devices.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Spread {
    /// Standard deviation relative to the design value.
    Relative(f64),
    /// Standard deviation in the quantity's unit.
    Absolute(f64),
}

/// The tolerance of one quantity of a design.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Tolerance {
    /// The quantity; `[*]` at its end: every element of an MJCF array, each its own draw
    /// (`drive_C[*]` → `drive_C[0]`, `drive_C[1]`, …).
    pub key: &'static str,
    pub spread: Spread,
    /// Unit of an absolute spread ("1" for relative ones).
    pub unit: &'static str,
    /// Where the number comes from ("our choice: …" when no source states it).
    pub source: &'static str,
}

/// The devices of this repository and their tolerance tables.
pub const DEVICES: [(&str, &[Tolerance]); 3] =
    [("piezo_stage", PIEZO_STAGE), ("scanner_ch4", SCANNER_CH4), ("scanner_ch5", SCANNER_CH5)];

/// The tolerance table of a device folder name.
pub fn tolerances(device: &str) -> Result<&'static [Tolerance], String> {
    DEVICES.iter().find(|(d, _)| *d == device).map(|(_, t)| *t).ok_or_else(|| {
        format!(
            "device_seed needs the fabrication tolerances of device {device:?}, and only {:?} have them",
            DEVICES.map(|(d, _)| d)
        )
    })
}

const fn rel(key: &'static str, sigma: f64, source: &'static str) -> Tolerance {
    Tolerance { key, spread: Spread::Relative(sigma), unit: "1", source }
}
const fn abs(key: &'static str, sigma: f64, unit: &'static str, source: &'static str) -> Tolerance {
    Tolerance { key, spread: Spread::Absolute(sigma), unit, source }
}

const FLEXURE: &str = "our choice: a flexure's stiffness goes with its width cubed; 1 % of width (a few µm of a DRIE or wire-EDM cut) is 3 %";
const DAMPING: &str =
    "our choice: the quality factor of MEMS and piezo flexures varies by tens of percent with packaging and air gap";
const MASS: &str = "our choice: thickness and assembly (glue, IMU package) tolerance of the moving part";
const FEEDTHROUGH: &str = "our choice: stray capacitance of the wiring between drive and sense lines";

/// Case A: the piezo micro-stage (plant) and its parallel-plate electrodes (ParallelPlateSensor).
pub const PIEZO_STAGE: &[Tolerance] = &[
    rel("stiffness.x", 0.03, FLEXURE),
    rel("stiffness.y", 0.03, FLEXURE),
    rel("stiffness.z", 0.03, FLEXURE),
    rel("stiffness.rx", 0.03, FLEXURE),
    rel("stiffness.ry", 0.03, FLEXURE),
    rel("stiffness.rz", 0.03, FLEXURE),
    rel("damping.x", 0.2, DAMPING),
    rel("damping.y", 0.2, DAMPING),
    rel("damping.z", 0.2, DAMPING),
    rel("damping.rx", 0.2, DAMPING),
    rel("damping.ry", 0.2, DAMPING),
    rel("damping.rz", 0.2, DAMPING),
    rel("inertia", 0.02, MASS),
    rel("pzt_gain", 0.1, "piezo stack datasheets state the free stroke per volt within ±10–20 %"),
    abs("pzt_misalignment", 0.005, "rad", "our choice: ±0.3° placement of a leg pair (about the design's 0.02 rad)"),
    abs(
        "pzt_gain_mismatch",
        0.005,
        "1",
        "our choice: the two legs of a pair matched to 0.5 % (about the design's 1 %)",
    ),
    abs("gap.1A", 0.3e-6, "m", "our choice: 0.3 µm of the 19.2 µm gap per electrode (spacer and bond line flatness)"),
    abs("gap.1B", 0.3e-6, "m", "as gap.1A"),
    abs("gap.2A", 0.3e-6, "m", "as gap.1A"),
    abs("gap.2B", 0.3e-6, "m", "as gap.1A"),
    rel("eta.1A", 0.01, "1 % feedback resistors and bias of each transimpedance channel"),
    rel("eta.1B", 0.01, "as eta.1A"),
    rel("eta.2A", 0.01, "as eta.1A"),
    rel("eta.2B", 0.01, "as eta.1A"),
    rel("k_ft.1A", 0.2, FEEDTHROUGH),
    rel("k_ft.1B", 0.2, FEEDTHROUGH),
    rel("k_ft.2A", 0.2, FEEDTHROUGH),
    rel("k_ft.2B", 0.2, FEEDTHROUGH),
];

const COMB_C: &str = "our choice: comb-finger overlap and gap (DRIE sidewall) vary the capacitance by a few percent";
const COMB_WIDTH: &str = "our choice: finger length and tip shape set the angular width";
const COMB_CENTRE: &str =
    "our choice: misalignment of the finger sets (0.2 mrad is 5 % of case B's 3.7 mrad threshold)";
const PARASITIC: &str = "our choice: pad and wiring capacitance";

/// Case B: the micro-scanner of dissertation ch. 4 (plant) with its separate sensing comb
/// (its torque in the plant, its readout in CombSensor).
pub const SCANNER_CH4: &[Tolerance] = &[
    rel("stiffness", 0.05, "our choice: a torsion hinge's stiffness goes with w³·t; 1.5 % of its width is ~5 %"),
    rel("damping", 0.2, DAMPING),
    rel("inertia", 0.02, MASS),
    rel("drive_C[*]", 0.05, COMB_C),
    rel("drive_width[*]", 0.03, COMB_WIDTH),
    abs("drive_center[*]", 0.2e-3, "rad", COMB_CENTRE),
    rel("drive_Cb", 0.1, PARASITIC),
    rel("sense_C[*]", 0.05, COMB_C),
    rel("sense_width[*]", 0.03, COMB_WIDTH),
    abs("sense_center[*]", 0.2e-3, "rad", COMB_CENTRE),
    abs(
        "sense_asymmetry",
        0.03,
        "1",
        "our choice: unequal finger sets on the two sides; asymmetry a adds a shoulder term of amplitude abs(a)·C at centre + sign(a)·width",
    ),
    rel("sense_Cb", 0.1, PARASITIC),
    rel("sense_k_ft", 0.2, FEEDTHROUGH),
];

/// Case C: the endomicroscope scanner of dissertation ch. 5 (plant) whose drive electrodes are
/// also the sensor (their torque in the plant, their capacitance in AmdmCircuit).
pub const SCANNER_CH5: &[Tolerance] = &[
    rel("stiffness", 0.05, "our choice: as scanner_ch4's hinge"),
    rel("damping", 0.2, DAMPING),
    rel("inertia", 0.02, MASS),
    rel("drive_C[*]", 0.05, COMB_C),
    rel("drive_width[*]", 0.03, COMB_WIDTH),
    abs("drive_center[*]", 0.2e-3, "rad", "our choice: misalignment of the electrode sets"),
    rel("drive_Cb", 0.1, PARASITIC),
    rel("C_p", 0.1, "our choice: the AMDM input's pad and cable capacitance"),
];

/// One fabricated device: the seed and its design's tolerance table.
#[derive(Clone, Copy, Debug)]
pub struct Device {
    seed: i32,
    table: &'static [Tolerance],
}

impl Device {
    /// The device `seed` of the design `device` (a folder name of [`DEVICES`]). Seed 0 is the
    /// nominal design and needs no table.
    pub fn new(device: &str, seed: i32) -> Result<Device, String> {
        if seed < 0 {
            return Err(format!("device_seed = {seed} must not be negative (0 is the nominal design)"));
        }
        let table = if seed == 0 { tolerances(device).unwrap_or(&[]) } else { tolerances(device)? };
        Ok(Device { seed, table })
    }

    pub fn seed(&self) -> i32 {
        self.seed
    }

    pub fn is_nominal(&self) -> bool {
        self.seed == 0
    }

    /// The tolerance of `key` (an array element `name[i]` matches the row `name[*]`).
    pub fn tolerance(&self, key: &str) -> Option<&'static Tolerance> {
        let base = key.find('[').map(|i| &key[..i]);
        self.table.iter().find(|t| match (t.key.strip_suffix("[*]"), base) {
            (Some(row), Some(b)) => row == b,
            (None, _) => t.key == key,
            _ => false,
        })
    }

    /// The number `z(seed, key)` of this device's quantity: standard normal truncated at ±3, a
    /// function of the seed and the key alone.
    pub fn z(&self, key: &str) -> f64 {
        standard_normal(self.seed, key)
    }

    /// The device's value of the quantity `key` whose design value is `design`. Seed 0, and a key
    /// the design has no tolerance for, give `design` unchanged (bit for bit).
    pub fn value(&self, key: &str, design: f64) -> f64 {
        if self.is_nominal() {
            return design;
        }
        match self.tolerance(key).map(|t| t.spread) {
            Some(Spread::Relative(s)) => design * (1.0 + s * self.z(key)),
            Some(Spread::Absolute(s)) => design + s * self.z(key),
            None => design,
        }
    }

    /// [`value`](Self::value) for every element of the MJCF array `name` (keys `name[i]`).
    pub fn values(&self, name: &str, design: &[f64]) -> Vec<f64> {
        design.iter().enumerate().map(|(i, &x)| self.value(&format!("{name}[{i}]"), x)).collect()
    }
}

impl Device {
    /// The comb profile `prefix` (`drive`, `sense`) of this device from its design terms in the
    /// MJCF's order (`<prefix>_C`, `_width`, `_center` element i is `terms[i]`) and base `cb`:
    /// each amplitude, width, centre and the base drawn (keys `<prefix>_C[i]`, …), then the
    /// asymmetry `<prefix>_asymmetry` if the design has one ([`GaussianSum::with_shoulder`]).
    /// The plants build their MJCF profiles through this and the circuits theirs, so both carry
    /// the same device.
    pub fn gaussian_sum(&self, prefix: &str, terms: &[GaussianTerm], cb: f64) -> Result<GaussianSum, String> {
        let drawn: Vec<GaussianTerm> = terms
            .iter()
            .enumerate()
            .map(|(i, t)| GaussianTerm {
                amplitude: self.value(&format!("{prefix}_C[{i}]"), t.amplitude),
                center: self.value(&format!("{prefix}_center[{i}]"), t.center),
                width: self.value(&format!("{prefix}_width[{i}]"), t.width),
            })
            .collect();
        let sum = GaussianSum::new(self.value(&format!("{prefix}_Cb"), cb), &drawn)
            .map_err(|e| format!("capacitance profile {prefix} of device {}: {e}", self.seed))?;
        let key = format!("{prefix}_asymmetry");
        if self.is_nominal() || self.tolerance(&key).is_none() {
            return Ok(sum);
        }
        sum.with_shoulder(self.value(&key, 0.0))
    }
}

fn fnv1a(seed: i32, key: &str) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for b in seed.to_le_bytes().iter().chain(key.as_bytes()) {
        h ^= u64::from(*b);
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    h
}

fn splitmix64(x: &mut u64) -> u64 {
    *x = x.wrapping_add(0x9E37_79B9_7F4A_7C15);
    let mut z = *x;
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// Standard normal (Box–Muller) from the stream of (seed, key), redrawn until |z| ≤ 3.
fn standard_normal(seed: i32, key: &str) -> f64 {
    let mut x = fnv1a(seed, key);
    loop {
        // 53-bit uniforms in (0, 1] and [0, 1)
        let u1 = ((splitmix64(&mut x) >> 11) as f64 + 1.0) / (1u64 << 53) as f64;
        let u2 = (splitmix64(&mut x) >> 11) as f64 / (1u64 << 53) as f64;
        let z = (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos();
        if z.abs() <= 3.0 {
            return z;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn seed_zero_is_the_design_bit_for_bit() {
        let d = Device::new("scanner_ch4", 0).expect("nominal");
        for x in [1.540152398444676e-05, -0.0, 3.7e-3, f64::MIN_POSITIVE] {
            assert_eq!(d.value("stiffness", x).to_bits(), x.to_bits());
            assert_eq!(d.value("sense_center[0]", x).to_bits(), x.to_bits());
        }
        // a folder without a table is fine at seed 0 (a user's own device), refused otherwise
        assert!(Device::new("my_device", 0).is_ok());
        let e = Device::new("my_device", 3).expect_err("no tolerances");
        assert!(e.contains("my_device") && e.contains("scanner_ch4"), "{e}");
        assert!(Device::new("scanner_ch4", -1).expect_err("negative").contains("-1"));
    }

    #[test]
    fn a_draw_depends_on_seed_and_key_only() {
        let a = Device::new("scanner_ch4", 7).expect("device");
        let b = Device::new("scanner_ch4", 7).expect("device");
        // order of asking does not matter
        let first = a.value("sense_C[0]", 2e-12);
        let _ = b.value("stiffness", 1.0);
        assert_eq!(b.value("sense_C[0]", 2e-12).to_bits(), first.to_bits());
        assert_ne!(a.z("sense_C[0]"), a.z("sense_C[1]"));
        assert_ne!(a.z("stiffness"), Device::new("scanner_ch4", 8).expect("device").z("stiffness"));
        // relative and absolute spreads
        let z = a.z("stiffness");
        assert_eq!(a.value("stiffness", 2.0), 2.0 * (1.0 + 0.05 * z));
        let zc = a.z("sense_center[0]");
        assert_eq!(a.value("sense_center[0]", 3.7e-3), 3.7e-3 + 0.2e-3 * zc);
        // a key without a tolerance stays the design
        assert_eq!(a.value("no_such_quantity", 1.5), 1.5);
    }

    #[test]
    fn the_draws_are_a_truncated_standard_normal() {
        let n = 20_000;
        let z: Vec<f64> = (1..=n).map(|s| standard_normal(s, "stiffness")).collect();
        let mean = z.iter().sum::<f64>() / n as f64;
        let var = z.iter().map(|x| (x - mean) * (x - mean)).sum::<f64>() / (n - 1) as f64;
        assert!(z.iter().all(|x| x.abs() <= 3.0));
        // N(0,1) truncated at ±3 has variance 0.9733; 20 000 draws: s.e. of the mean 0.007
        assert!(mean.abs() < 0.03, "mean {mean}");
        assert!((var - 0.9733).abs() < 0.04, "variance {var}");
        // keys of one seed are not correlated
        let w: Vec<f64> = (1..=n).map(|s| standard_normal(s, "damping")).collect();
        let r = z.iter().zip(&w).map(|(a, b)| a * b).sum::<f64>() / n as f64;
        assert!(r.abs() < 0.03, "correlation {r}");
    }

    #[test]
    fn array_rows_match_their_elements_only() {
        let d = Device::new("scanner_ch5", 1).expect("device");
        assert_eq!(d.tolerance("drive_C[1]").map(|t| t.key), Some("drive_C[*]"));
        assert_eq!(d.tolerance("drive_C").map(|t| t.key), None);
        assert_eq!(d.tolerance("drive_Cb").map(|t| t.key), Some("drive_Cb"));
        for (_, table) in DEVICES {
            for t in table {
                match t.spread {
                    Spread::Relative(s) | Spread::Absolute(s) => assert!(s > 0.0 && s < 1.0, "{t:?}"),
                }
                assert!(!t.source.is_empty());
            }
        }
    }
}
