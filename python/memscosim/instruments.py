"""The simulated instruments the cases share.

`Reference`: the reference instrument of an identification (case A's LDV, the PSD of cases B and
C) — what the laboratory measures the motion with beside the sensor under test. Each case gives
it its documented delay, bias and noise; the identification finds and removes delay and bias
from the records alone (`Reference.corrected`), never from these values.

`DRIVE_AMPLIFIER`: the high-voltage drive amplifier of cases B and C (MicroScannerPlant's
`amp_bandwidth`, `amp_noise`; the FMU's default is an ideal amplifier).

`PZT_AMPLIFIER`: a piezo stack driver for case A's stage (PiezoStagePlant's `amp_bandwidth`,
`amp_noise`, one amplifier per drive channel; the FMU's default is an ideal amplifier), used by
every case A pipeline (`case_a.cosim.PLANT_DEFAULTS`).
"""
import numpy as np

#: The TEGAM 2340 (gain 20) that drives the scanners of sections 4.4.1 and 5.4.1. The dissertation
#: gives neither its bandwidth nor its noise; ours: a first-order 1 MHz bandwidth (the chain of
#: section 5.4.1 passes case C's 500 kHz carrier through it, so its bandwidth is well above that;
#: at case C's 31 kHz drive the lag is 1.8 deg) and a white noise density of 1 uV/sqrt(Hz) referred
#: to its output (1.25 mV rms over its bandwidth, the order of a bench high-voltage amplifier's few
#: mV rms). The electrodes get its output (`v_amp`, `dv_amp`), the estimators the command.
DRIVE_AMPLIFIER = dict(amp_bandwidth=1e6, amp_noise=1e-6)

#: The PZT drive of case A's stage. The dissertation gives no amplifier for it; ours (our choice):
#: a piezo stack driver's small-signal bandwidth with the stack's capacitive load, first order at
#: 25 kHz (such drivers reach some tens of kHz into a stack of tens of nF; at the 1700 Hz tilt
#: mode the lag is atan(1700/25e3) = 3.9 deg and the gain 0.23 % low), and a white noise density
#: of 5 uV/sqrt(Hz) referred to its output (0.99 mV rms over its bandwidth, amp_noise*sqrt(pi
#: f_b/2): the order of the mV rms a stack driver states, 0.1 % of case A's 1 V drive). The legs
#: get its output; the sensor's drive feedthrough sees it through the plant's `v_amp`, `dv_amp`;
#: the estimator keeps the command.
PZT_AMPLIFIER = dict(amp_bandwidth=25e3, amp_noise=5e-6)


class Reference:
    """A reference instrument: at the sample instants t of the true signal x(t) (given on the same
    grid) it reads

        x(t - delay) + bias + white noise N(0, noise^2)

    - `interpolation`: how x(t - delay) falls between samples: 'linear' (np.interp) or 'cubic'
      (scipy's CubicSpline: a linear one would shrink a 1700 Hz amplitude sampled at 625 kHz by
      up to (2 pi f Ts)^2/8 = 36 ppm, an artefact no LDV has);
    - `rest`: the signal before the record starts (t - delay < t[0]): None holds the first
      sample, a number is that value (0: the motion at rest);
    - the noise is drawn by numpy's default_rng(seed), one normal per sample, after the signal:
      a record's reading depends on its seed only, never on what was measured before.
    No quantisation (none of the cases' instruments has one)."""

    def __init__(self, delay, bias, noise, interpolation='linear', rest=None):
        if interpolation not in ('linear', 'cubic'):
            raise ValueError(f"interpolation {interpolation!r}: 'linear' or 'cubic'")
        self.delay, self.bias, self.noise = delay, bias, noise
        self.interpolation, self.rest = interpolation, rest

    def __repr__(self):
        return (f'Reference(delay={self.delay!r}, bias={self.bias!r}, noise={self.noise!r}, '
                f'interpolation={self.interpolation!r}, rest={self.rest!r})')

    def measure(self, t, x, seed, noise=None):
        """The instrument's samples at times t of the true signal x(t); `noise` overrides the
        noise standard deviation for this record (e.g. a scaled noise level)."""
        t = np.asarray(t)
        td = t - self.delay
        if self.interpolation == 'cubic':
            from scipy.interpolate import CubicSpline
            w = CubicSpline(t, x)(np.maximum(td, t[0]))
        else:
            w = np.interp(td, t, x)
        if self.rest is not None:
            w = np.where(td >= t[0], w, self.rest)
        rng = np.random.default_rng(seed)
        return w + self.bias + rng.normal(0.0, self.noise if noise is None else noise, len(t))

    @staticmethod
    def corrected(t, y, delay, bias, past_end=None):
        """A reading y (at times t) with an identified delay and bias removed, on the same grid:
        y(t + delay) - bias by linear interpolation; past the record's end the last sample, or
        `past_end` (e.g. NaN)."""
        return np.interp(t + delay, t, y, right=past_end) - bias
