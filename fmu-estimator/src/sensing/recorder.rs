//! What stands between a sensing circuit's analog output and the recorded voltage, shared by
//! the three circuit FMUs: the 1/f part of the output noise (`mems_core::flicker`, above the
//! white noise each FMU already draws) and the DAQ's converter (`mems_core::adc`).
//!
//! - the 1/f part of each channel comes from its own octave bank, all banks drawn from one
//!   generator seeded `seed + 2^63` (never the seed of a white stream, which is below 2^31), so
//!   the white samples are those of the same seed without the 1/f part;
//! - the converter quantises `analog + white + 1/f`; a sample beyond full scale is clipped,
//!   counted (`clipped`), and the first clipped sample of a run is reported once as a warning.
//!
//! Off (`noise_corner = 0` and `adc_bits = 0`) it draws nothing and passes values bit for bit.
use serde::{Deserialize, Serialize};

use mems_core::adc::Adc;
use mems_core::flicker::Flicker;
use mems_core::noise::Rng;

/// The 1/f stream's seed for an FMU `seed`.
pub fn flicker_seed(seed: i32) -> u64 {
    (seed as u64) | (1 << 63)
}

#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Recorder {
    adc: Adc,
    flicker: Vec<Flicker>,
    rng: Rng,
    /// clipped samples so far (all channels)
    clipped: u64,
    /// a clip happened in the last step for the first time (taken by `take_warning`)
    #[serde(skip)]
    warn: bool,
}

impl Recorder {
    /// `channels` channels with white noise of `sigma` per sample, 1/f corner `corner` \[Hz\],
    /// converter `bits`, `range` \[V\]. Messages name the variables.
    pub fn new(channels: usize, sigma: f64, corner: f64, bits: i32, range: f64, seed: i32) -> Result<Self, String> {
        let fl = Flicker::new(corner, sigma)?;
        Ok(Recorder {
            adc: Adc::new(bits, range)?,
            flicker: vec![fl; channels],
            rng: Rng::new(flicker_seed(seed)),
            clipped: 0,
            warn: false,
        })
    }

    /// `Err` (naming the step sizes) unless a step of `h` can be taken.
    pub fn check_step(&self, h: f64) -> Result<(), String> {
        self.flicker.first().map_or(Ok(()), |f| f.check_step(h))
    }

    /// Adds the 1/f sample of a step of `h` to each channel's noise `noise[i]`. Call after
    /// [`Recorder::check_step`]: an `Err` here can only be the same refusal.
    pub fn add_flicker(&mut self, h: f64, noise: &mut [f64]) -> Result<(), String> {
        for (f, n) in self.flicker.iter_mut().zip(noise) {
            *n += f.sample(h, &mut self.rng)?;
        }
        Ok(())
    }

    /// The recorded value of `y` and whether it was clipped.
    #[inline]
    pub fn record(&self, y: f64) -> (f64, bool) {
        self.adc.quantise(y)
    }

    /// Counts the clipped samples of a step (`n`); the first of a run raises the warning.
    pub fn count_clipped(&mut self, n: u64) {
        if n > 0 && self.clipped == 0 {
            self.warn = true;
        }
        self.clipped = self.clipped.saturating_add(n);
    }

    /// Clipped samples so far, as an FMI Integer.
    pub fn clipped(&self) -> i32 {
        self.clipped.min(i32::MAX as u64) as i32
    }

    /// The warning of the first clipped sample, once.
    pub fn take_warning(&mut self, what: &str) -> Option<String> {
        if !std::mem::take(&mut self.warn) {
            return None;
        }
        Some(format!(
            "{what} clipped at the converter's full scale +-adc_range = {:e} V ({} clipped sample(s) so far; further clips are counted in adc_clipped, not logged)",
            self.adc.range(),
            self.clipped
        ))
    }

    /// Accepts a recorder read back from an FMU state against `fresh` (built from the same
    /// parameters): the same converter and as many banks, each bank checked
    /// (`Flicker::check_restored`), all started at the same step; a count of 0 without a
    /// converter.
    pub fn check_restored(&mut self, fresh: &Recorder) -> Result<(), String> {
        mems_core::state_check::same("the converter", &self.adc, &fresh.adc)?;
        mems_core::state_check::ensure(self.flicker.len() == fresh.flicker.len(), || {
            format!("the state holds {} 1/f banks, the parameters give {}", self.flicker.len(), fresh.flicker.len())
        })?;
        for (f, g) in self.flicker.iter_mut().zip(&fresh.flicker) {
            f.check_restored(g)?;
        }
        let h0 = self.flicker.first().map_or(0.0, |f| f.step_size());
        mems_core::state_check::ensure(self.flicker.iter().all(|f| f.step_size().to_bits() == h0.to_bits()), || {
            "the 1/f banks of the channels are built for different steps".to_string()
        })?;
        mems_core::state_check::ensure(self.adc.is_on() || self.clipped == 0, || {
            format!("the state counts {} clipped samples without a converter", self.clipped)
        })?;
        self.warn = false;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_count_without_a_converter_or_mixed_steps_are_refused() {
        let fresh = Recorder::new(2, 1.0, 10.0, 0, 0.0, 1).expect("recorder");
        let mut r = fresh.clone();
        r.clipped = 2;
        assert!(r.check_restored(&fresh).expect_err("count").contains("2 clipped samples without a converter"));
        let mut r = fresh.clone();
        let mut n = [0.0; 1];
        r.flicker[0].sample(1e-3, &mut Rng::new(1)).expect("step");
        r.flicker[1].sample(2e-3, &mut Rng::new(1)).expect("step");
        let _ = &mut n;
        let mut r: Recorder = bincode::deserialize(&bincode::serialize(&r).expect("encode")).expect("decode");
        assert!(r.check_restored(&fresh).expect_err("steps").contains("different steps"));
    }

    #[test]
    fn the_warning_is_raised_once_per_run() {
        let mut r = Recorder::new(1, 0.0, 0.0, 8, 1.0, 1).expect("recorder");
        r.count_clipped(0);
        assert!(r.take_warning("y").is_none());
        r.count_clipped(2);
        let w = r.take_warning("y").expect("first clip");
        assert!(w.contains("y clipped") && w.contains("1e0 V") && w.contains("2 clipped"), "{w}");
        assert!(r.take_warning("y").is_none());
        r.count_clipped(1);
        assert!(r.take_warning("y").is_none(), "once per run");
        assert_eq!(r.clipped(), 3);
    }
}
