"""Case A identification from simulated experiments only (SPEC §4.6, dissertation §3.5.4).

The experiments run the coupled plant -> sensor chain of `case_a.cosim` (estimator off) and a
simulated LDV. Everything identified comes from the records: the plant's and sensor's true
parameters are never read here (`TRUE_FOR_REPORT` is the README's table, printed beside the
identified values only).

Our documented choices for the simulated instruments (not the dissertation's, which gives none):
  LDV      velocity output omega(t - 6.9 us) + bias 0.15 rad/s + white noise 0.02 rad/s per sample
  sensor   noise_sigma 1e-4 V per channel per sample, feedthrough k_ft = 2e-8 s (y_ft = k_ft du/dt,
           0.26 mV at 1.2 V / 1700 Hz, about 40 % of the motion signal of channel 1A)

Steps (each a function): LDV.measure / find_delay_bias (a), circle_fit / identify_stage (b),
feedthrough_cancel (c), identify_gap_gain (d), identify_R (e), identify_Q (f), write_params.
"""
import json
import math
import os

import numpy as np

from .. import RESULTS, fmu_path
from ..instruments import Reference
from ..qsearch import log_bisect
from .cosim import CH, ESTIMATOR_KEYS, TS, estimator_fmu_parameters, run
from .. import identification
from ..slave import Slave

#: the simulated LDV (velocity output; before a record starts the stage is at rest)
LDV = Reference(delay=6.9e-6, bias=0.15, noise=0.02, interpolation='cubic', rest=0.0)
LDV_DELAY, LDV_BIAS, LDV_NOISE = LDV.delay, LDV.bias, LDV.noise
SENSOR_NOISE, K_FT = 1e-4, 2e-8
ETA_NOM, DN_NOM = -2.40752e7, 19.2e-6
#: the design's drive frequency [Hz]: the dissertation's 1700 Hz, DETUNING below its 1714.5 Hz mode.
#: On a device the drive goes DETUNING below the device's own ring-down frequency (drive_frequency):
#: a fixed 1700 Hz would sit on the resonance of a device 1 % softer (the half-power band is
#: +-8.6 Hz), its motion 2.4 times the design's and near plate contact (measured on device 2)
F_DRIVE = 1700.0
DETUNING = 14.5
#: offset of the plant's noise seed from an experiment's seed (plant_with_seed)
PLANT_SEED = 50_000
TRUE_FOR_REPORT = dict(omega_n=2 * math.pi * 1714.5, zeta=0.005, b_c=3782.5, D_n_ref=19.2e-6,
                       dDn_dT=10e-9, eta=-2.40752e7, ldv_delay=LDV_DELAY, ldv_bias=LDV_BIAS)


def true_dn(temperature):
    return TRUE_FOR_REPORT['D_n_ref'] + TRUE_FOR_REPORT['dDn_dT'] * (temperature - 22.9)


# ---------------------------------------------------------------------------------------------
# (a) the removal of the LDV's delay and bias (the LDV itself: LDV, memscosim.instruments)
def _fourier(t, x, freq, harmonics):
    """Least-squares Fourier series of x(t) at the fundamental freq: coefficients c0, (a_h, b_h)."""
    w = 2 * math.pi * freq
    cols = [np.ones_like(t)]
    for h in range(1, harmonics + 1):
        cols += [np.cos(h * w * t), np.sin(h * w * t)]
    coef, *_ = np.linalg.lstsq(np.column_stack(cols), x, rcond=None)
    return coef


def select_harmonics(t, x, freq, hmax=10, k=3.0):
    """The highest harmonic whose amplitude exceeds k standard errors of the noise (residual sd of
    an hmax fit times sqrt(2/N)) - the cut that keeps the waveform's shape and drops the noise."""
    coef = _fourier(t, x, freq, hmax)
    resid = x - _eval_fourier(coef, t, freq)
    se = float(np.std(resid)) * math.sqrt(2.0 / len(x))
    amps = np.hypot(coef[1::2], coef[2::2])
    sig = np.nonzero(amps > k * se)[0]
    return int(sig[-1]) + 1 if len(sig) else 1


def _eval_fourier(coef, t, freq, deriv=0, integ=False):
    w = 2 * math.pi * freq
    out = np.full_like(t, 0.0 if (deriv or integ) else coef[0])
    for h in range(1, (len(coef) - 1) // 2 + 1):
        a, b = coef[2 * h - 1], coef[2 * h]
        c, s = np.cos(h * w * t), np.sin(h * w * t)
        if integ:          # zero-mean antiderivative
            out += (a * s - b * c) / (h * w)
        else:
            out += a * c + b * s
    return out


def find_delay_bias(t_ldv, ldv, t_ref, ref, max_lag=30):
    """Delay of the LDV behind an undelayed reference signal proportional to omega (here the
    feedthrough-cancelled sensor signal y_1A - y_2A, which needs no model parameter), by cross-
    correlation (Hann-weighted) over integer lags with parabolic sub-sample refinement; then the bias by least
    squares ldv(t + d) = a ref(t) + b. Both records on the same uniform grid of step TS, their
    start times may differ. Returns (delay [s], bias [rad/s], scale a)."""
    x = ldv - np.mean(ldv)
    r = ref - np.mean(ref)
    n = min(len(x), len(r)) - 2 * max_lag
    lags = np.arange(-max_lag, max_lag + 1)
    # Hann-weighted: without the taper the window edges of a narrow-band signal bias the peak
    # (by 0.3 samples for 20 ms of a 1700 Hz sine)
    rw = r[max_lag:max_lag + n] * np.hanning(n)
    c = np.array([np.dot(x[max_lag + L:max_lag + L + n], rw) for L in lags])
    c *= np.sign(c[max_lag])  # the reference may be of either sign (eta < 0)
    i = int(np.argmax(c))
    if 0 < i < len(c) - 1:
        frac = 0.5 * (c[i - 1] - c[i + 1]) / (c[i - 1] - 2 * c[i] + c[i + 1])
    else:
        frac = 0.0
    lag = lags[i] + frac
    delay = lag * TS + (t_ldv[0] - t_ref[0])
    shifted = np.interp(t_ref + delay, t_ldv, ldv)
    ok = (t_ref + delay >= t_ldv[0]) & (t_ref + delay <= t_ldv[-1])
    A = np.column_stack([ref[ok], np.ones(int(ok.sum()))])
    (a, b), *_ = np.linalg.lstsq(A, shifted[ok], rcond=None)
    return float(delay), float(b), float(a)


def correct_ldv(t_ldv, ldv, delay, bias):
    """LDV with its delay and bias removed: (times, omega) with omega(t) = ldv(t + delay) - bias."""
    return t_ldv - delay, ldv - bias


# ---------------------------------------------------------------------------------------------
# (c) bias on/off feedthrough cancellation
def plant_with_seed(plant, seed):
    """The plant parameters of an experiment whose noise seed is `seed`: the stage's own noise
    (its gyro, its drive amplifier) gets a stream of its own per experiment (seed + PLANT_SEED),
    unless the caller set one: records that are independent in their sensor noise are so in the
    plant's too (a calibration trial does not repeat another's gyro noise)."""
    p = dict(plant or {})
    p.setdefault('seed', PLANT_SEED + int(seed))
    return p


def drive_frequency(f_ring):
    """The bias on/off, test and calibration records' drive frequency [Hz] on a device whose
    ring-down shows f_ring: DETUNING below it, to the nearest hertz (1700 Hz on the design)."""
    return float(round(f_ring - DETUNING))


def whole_periods(freq, record):
    """(frequency, samples) of a record of about `record` s at about `freq` whose samples hold a
    whole number of drive periods: the bias-off record must repeat the bias-on record's drive
    sample for sample. The frequency moves by at most freq*TS/(2 record) (0.03 Hz for 40 ms)."""
    m = max(1, int(round(record * freq)))
    n = int(round(m / (freq * TS)))
    if abs(n * TS * freq - m) < 1e-9:
        return float(freq), n
    return m / (n * TS), n


def feedthrough_experiment(temperature=22.9, amp=1.2, freq=F_DRIVE, settle=0.12, record=0.02,
                           seed=11, ldv_seed=5, sensor_noise=SENSOR_NOISE, plant=None, noise=1.0):
    """One drive, settle, then `record` s with the bias on followed by `record` s with it off
    (each a whole number of drive periods, `whole_periods`: 20 ms = 34 periods at 1700 Hz; the
    returned 'freq' is the one driven). Returns the on-record u, the raw y of both records, the
    LDV (raw) and their times."""
    freq, n_rec = whole_periods(freq, record)
    n_settle = int(round(settle / TS))
    n = n_settle + 2 * n_rec
    w = 2 * math.pi * freq
    k = np.arange(n)
    u = amp * np.sin(w * k * TS)
    du = amp * w * np.cos(w * k * TS)
    on_end = n_settle + n_rec
    r = run(n * TS, lambda t: (amp * math.sin(w * t), amp * w * math.cos(w * t)), temperature=temperature,
            with_estimator=False, sensor=dict(noise_sigma=noise * sensor_noise, seed=seed, k_ft=K_FT),
            plant=plant_with_seed(plant, seed), bias_schedule=lambda i: i < on_end)
    ldv = LDV.measure(r['t'], r['truth_omega'], ldv_seed, noise=noise * LDV_NOISE)
    on = slice(n_settle, on_end)
    off = slice(on_end, n)
    # u: the amplified driving voltage at t_k as the DAQ records it (dissertation section 3.6.1: the
    # scope acquired the sensing circuits, the LDV and the amplified driving voltage) - the
    # estimator's input; the command itself behind an ideal amplifier
    return dict(t_y=k[on] * TS, u=r['u_drive'][on], u_command=u[on], du=du[on], y_on=r['y'][on], y_off=r['y'][off],
                t_ldv=r['t'][on], ldv=ldv[on], truth_omega=r['truth_omega'][on],
                truth_theta=r['truth_theta'][on], gyro=r['gyro'][on], temperature=temperature, amp=amp,
                freq=freq, settle=settle, record_s=n_rec * TS)


def feedthrough_cancel(y_on, y_off):
    """The motion signal: bias-on record minus the identical-drive bias-off record."""
    return np.asarray(y_on) - np.asarray(y_off)


# ---------------------------------------------------------------------------------------------
# (b) circle fit of the stepped-sine sweep
def sweep_experiment(freqs=tuple(range(1711, 1720)), amp=0.8, settle_first=0.06, settle=0.03,
                     window=0.015, temperature=22.9, ldv_seed=7, plant=None, noise=1.0):
    """Phase-continuous stepped sine through the plant; the LDV records omega. Returns per
    frequency the LDV samples and times of its measurement window, plus the drive phase model."""
    segs, u = sweep_plan(freqs, amp, settle_first, settle, window)
    r = run(len(u) * TS, u, temperature=temperature, with_estimator=False, plant=plant_with_seed(plant, ldv_seed))
    ldv = LDV.measure(r['t'], r['truth_omega'], ldv_seed, noise=noise * LDV_NOISE)
    settings = dict(freqs=list(freqs), amp=amp, settle_first=settle_first, settle=settle, window=window)
    # u: the amplified driving voltage the DAQ records (the command itself behind an ideal amplifier)
    return dict(sweep_segments(segs, r['t'], ldv, truth=r['truth_omega'], amp=amp), settings=settings, u=r['u_drive'])


def sweep_plan(freqs, amp, settle_first, settle, window):
    """The phase-continuous stepped sine: per step (freq, start time, start phase, samples,
    window samples) and the drive samples u."""
    segs, phase, t0 = [], 0.0, 0.0
    u_parts = []
    for i, f in enumerate(freqs):
        n = int(round(((settle_first if i == 0 else settle) + window) / TS))
        k = np.arange(n)
        ph = phase + 2 * math.pi * f * k * TS
        u_parts.append(amp * np.sin(ph))
        segs.append((f, t0, phase, n, int(round(window / TS))))
        phase = (phase + 2 * math.pi * f * n * TS) % (2 * math.pi)
        t0 += n * TS
    return segs, np.concatenate(u_parts)


def sweep_segments(segs, t_ldv, ldv, truth=None, amp=None):
    """The analysis's view of a stepped-sine record: each step's LDV window with its phase model."""
    out, start = [], 0
    for f, ts0, ph0, n, nw in segs:
        sl = slice(start + n - nw, start + n)
        seg = dict(freq=f, t_seg0=ts0, phase0=ph0, t_ldv=t_ldv[sl], ldv=ldv[sl], k0=sl.start)
        if truth is not None:
            seg['truth'] = truth[sl]
        out.append(seg)
        start += n
    return dict(segments=out, t_ldv=t_ldv, ldv=ldv, **({} if amp is None else dict(amp=amp)))


def ringdown_experiment(amp=1.0, pulse=2.5e-4, record=0.015, temperature=22.9, ldv_seed=8, plant=None, noise=1.0):
    """A short pulse on the main axis, then the free oscillation recorded by the LDV: the coarse
    look at the resonance that tells the stepped sine where to go (a device whose stiffness differs
    from the last one's has its resonance elsewhere)."""
    n_p, n = int(round(pulse / TS)), int(round((pulse + record) / TS))
    u = np.where(np.arange(n) < n_p, amp, 0.0)
    r = run(n * TS, u, temperature=temperature, with_estimator=False, plant=plant_with_seed(plant, ldv_seed))
    ldv = LDV.measure(r['t'], r['truth_omega'], ldv_seed, noise=noise * LDV_NOISE)
    return dict(t_ldv=r['t'][n_p:], ldv=ldv[n_p:], u=r['u_drive'], t_all=r['t'], ldv_all=ldv,
                settings=dict(amp=amp, pulse=pulse, record=record))


#: how far above the periodogram's median power the ring-down's peak must stand to be a resonance
RING_PROMINENCE = 100.0


def ringdown_frequency(ring, bias, lo=1000.0, hi=3000.0):
    """Frequency [Hz] of the free oscillation: the peak of the periodogram of the bias-corrected
    LDV (1 Hz grid, then parabolic interpolation of the log power; the slow decay broadens the
    peak symmetrically, the noise of 0.02 rad/s moves it by a few 0.1 Hz)."""
    t = ring['t_ldv'] - ring['t_ldv'][0]
    x = (ring['ldv'] - bias) * np.hanning(len(t))
    f = np.arange(lo, hi + 1.0)
    pw = np.abs(np.exp(-2j * math.pi * np.outer(f, t)) @ x) ** 2
    i = int(np.argmax(pw))
    if i in (0, len(f) - 1) or pw[i] < RING_PROMINENCE * float(np.median(pw)):
        raise RuntimeError(f'(ring-down) no resonance found between {lo:g} and {hi:g} Hz: the periodogram of the free '
                           f'oscillation peaks at {f[i]:g} Hz with {pw[i] / float(np.median(pw)):.3g} times its median power '
                           f'(a resonance stands {RING_PROMINENCE:g} times above it, inside the band)')
    a, b, c = np.log(pw[i - 1:i + 2])
    return float(f[i] + 0.5 * (a - c) / (a - 2 * b + c))


def sweep_frequencies(f_ring):
    """The stepped sine's nine 1 Hz steps around the ring-down's frequency: 3 below, 5 above, as
    the dissertation's 1711-1719 Hz sits about the 1714.5 Hz mode (that is what it gives there)."""
    f0 = math.floor(f_ring)
    return tuple(range(f0 - 3, f0 + 6))


def mobility_points(sweep, delay, bias):
    """Complex mobility omega/u per frequency from the corrected LDV and the recorded drive u
    (the amplified driving voltage at t_k, sweep['u']), as the estimator's model sees it: u held
    over each step (zero-order hold: factor sinc(x) e^{-jx}, x = Omega Ts / 2). Behind an
    ideal amplifier the recorded drive is the command amp sin(phi), whose phasor is -j amp."""
    pts = []
    u = sweep['u']
    for s in sweep['segments']:
        W = 2 * math.pi * s['freq']
        t, w = correct_ldv(s['t_ldv'], s['ldv'], delay, bias)
        ph = s['phase0'] + W * (t - s['t_seg0'])
        A = np.column_stack([np.cos(ph), np.sin(ph), np.ones_like(ph)])
        (a, b, _), *_ = np.linalg.lstsq(A, w, rcond=None)
        Wph = complex(a, -b)                       # omega = Re(Wph e^{j phi})
        ku = np.arange(s['k0'], s['k0'] + len(t))
        phu = s['phase0'] + W * (ku * TS - s['t_seg0'])
        Au = np.column_stack([np.cos(phu), np.sin(phu), np.ones_like(phu)])
        (au, bu, _), *_ = np.linalg.lstsq(Au, u[ku], rcond=None)
        x = W * TS / 2
        U = complex(au, -bu) * (math.sin(x) / x) * np.exp(-1j * x)
        pts.append((W, Wph / U))
    return np.array([p[0] for p in pts]), np.array([p[1] for p in pts])


def zoh_rate_response(u, wn, zeta, bc=1.0):
    """omega(t_{k+1}) of the linear stage model (SPEC §4.1) driven by u_k held over each step,
    from rest: the exact ZOH discretisation, run as a recursive filter."""
    import scipy.linalg as sl
    from scipy.signal import lfilter
    m = np.zeros((3, 3))
    m[:2, :2] = np.array([[0.0, 1.0], [-wn * wn, -2 * zeta * wn]]) * TS
    m[1, 2] = bc * TS
    e = sl.expm(m)
    phi, gam = e[:2, :2], e[:2, 2]
    # omega_{k+1} = [0 1] x_{k+1}, x_{k+1} = phi x_k + gam u_k: H(z) = [0 1] (I - phi z^-1)^-1 gam
    a1, a2 = -np.trace(phi), np.linalg.det(phi)
    b0 = gam[1]
    b1 = phi[1, 0] * gam[0] - phi[0, 0] * gam[1]
    return lfilter([b0, b1], [1.0, a1, a2], u)


def refine_output_error(sweep, delay, bias, wn0, zeta0):
    """Output-error least squares of (omega_n, zeta, b_c) on the whole stepped-sine record: the
    ZOH model's rate response to the recorded drive, delayed by the LDV's identified delay (cubic
    spline) plus its bias, against the raw LDV samples. The circle fit reads only the steady
    state of each step and is biased by what is left of the previous step's transient (75 ms of
    settling is 4 time constants: e^-4 = 1.8 % of the step's change); the output error uses the
    transients as information instead. b_c enters linearly and is solved for at every
    (omega_n, zeta) (variable projection); the start is the circle fit."""
    from scipy.interpolate import CubicSpline
    from scipy.optimize import least_squares
    t, ldv, u = sweep['t_ldv'], sweep['ldv'] - bias, sweep['u']
    td = np.maximum(t - delay, t[0])

    def unit(p):
        w = zoh_rate_response(u, wn0 * p[0], zeta0 * p[1])
        return np.where(t - delay >= t[0], CubicSpline(t, w)(td), 0.0)

    def resid(p):
        g = unit(p)
        bc = float(np.dot(g, ldv) / np.dot(g, g))
        return bc * g - ldv

    sol = least_squares(resid, [1.0, 1.0], x_scale=[1e-4, 1e-2], method='lm')
    g = unit(sol.x)
    bc = float(np.dot(g, ldv) / np.dot(g, g))
    rms = float(np.sqrt(np.mean(sol.fun ** 2)))
    return wn0 * sol.x[0], zeta0 * sol.x[1], bc, rms


def circle_fit(Om, Y):
    """Circle fit of the mobility Y(Omega) = b_c / (2 zeta wn + j (Omega^2 - wn^2)/Omega): its
    Nyquist plot is exactly a circle through the origin (viscous damping), diameter b_c/(2 zeta wn)
    along the centre's direction. Algebraic (Kasa) circle, then the angle gamma of each point about
    the centre gives tan(gamma/2) = (Omega^2 - wn^2)/(2 zeta wn Omega), a linear regression
    Omega^2 = wn^2 + (2 zeta wn) tan(gamma/2) Omega. Returns (wn, zeta, b_c, centre, radius)."""
    x, y = Y.real, Y.imag
    A = np.column_stack([x, y, np.ones_like(x)])
    (D, E, F), *_ = np.linalg.lstsq(A, -(x * x + y * y), rcond=None)
    c = complex(-D / 2, -E / 2)
    rad = math.sqrt(abs(c) ** 2 - F)
    gam = -np.angle((Y - c) / c)
    tt = np.tan(gam / 2)
    B = np.column_stack([np.ones_like(Om), tt * Om])
    (wn2, two_zw), *_ = np.linalg.lstsq(B, Om ** 2, rcond=None)
    wn = math.sqrt(wn2)
    zeta = two_zw / (2 * wn)
    bc = 2 * rad * two_zw
    return wn, zeta, bc, c, rad


# ---------------------------------------------------------------------------------------------
# (d) gap by crest-to-trough spacing, gain by amplitude
def crest_trough(wave, period):
    """lambda = time from the crest (maximum) to the following trough (minimum) of one cycle
    sampled uniformly (parabolic refinement of both extrema)."""
    m = len(wave)

    def refine(i, sgn):
        a, b, c = wave[(i - 1) % m], wave[i], wave[(i + 1) % m]
        den = a - 2 * b + c
        return i + (0.5 * (a - c) / den if den != 0 else 0.0)
    i_max = refine(int(np.argmax(wave)), 1)
    i_min = refine(int(np.argmin(wave)), -1)
    return ((i_min - i_max) % m) * period / m


def sensor_model_cycle(theta, omega, d_n, eta=ETA_NOM, ch='1A'):
    """The single-axis sensor model (ParallelPlateSensor, axes = 1, no noise, no feedthrough) on
    one cycle of theta, omega; returns y of channel ch."""
    out = np.empty(len(theta))
    # device_seed 0: this instance is the estimator's model of a channel, not the device on the
    # bench (inside devices.fabricated it would otherwise carry the device's gap and gain offsets
    # on top of d_n and eta, and the fit would return the design whatever the device)
    with Slave(fmu_path('ParallelPlateSensor'), 'model', axes=1, D_n=d_n, eta=eta, device_seed=0) as s:
        vr_in = [s.vr['theta_y'], s.vr['omega_y']]
        vr_out = [s.vr['y_' + ch]]
        for i, (th, om) in enumerate(zip(theta, omega)):
            s.fmu.setReal(vr_in, [th, om])
            out[i] = s.fmu.getReal(vr_out)[0]
    return out


def project(wave, tc, f, harmonics):
    """The cycle `wave` (on the uniform grid tc of one period) kept to its first `harmonics`
    harmonics and its mean: what a Fourier fit with that many harmonics can represent."""
    return _eval_fourier(_fourier(tc, wave, f, harmonics), tc, f)


def identify_gap_gain(exp, delay, bias, harmonics=None, grid=720, dn_bounds=(14e-6, 26e-6), method='waveform',
                      dn_fixed=None):
    """Per channel D_n and eta from one Fourier-averaged cycle of the feedthrough-cancelled signal
    against the sensor model driven by the de-delayed, de-biased LDV (omega; theta its zero-mean
    integral; the temperature enters the sensor, not the model: D_n identified at each
    temperature). Two criteria:

    - 'crest_trough' (the dissertation's Eq. 55 features): D_n minimising (lambda_meas -
      lambda_model)^2, then eta from the peak-to-peak ratio;
    - 'waveform' (default): D_n and eta minimising the squared difference of the measured cycle
      and the model cycle, both kept to the same harmonics (the measured cycle's 3-sigma cut),
      eta solved linearly at each D_n. White noise leaves every Fourier coefficient with the
      same variance, so this least squares is the maximum-likelihood fit of both parameters; the
      features above use two numbers of the cycle and compare a truncated measured cycle with an
      untruncated model one (a bias in eta that moves with the record length: the longer the
      record, the more harmonics pass the cut).
    `dn_fixed` (a gap [m]) skips the gap search and identifies only eta at that gap (the
    sensitivity study's "gain only" mechanism).
    Returns {ch: dict(D_n, eta, lam_meas, lam_model, harmonics)}."""
    from scipy.optimize import minimize_scalar
    f = exp['freq']
    T = 1.0 / f
    tl, wl = correct_ldv(exp['t_ldv'], exp['ldv'], delay, bias)
    cw = _fourier(tl, wl, f, harmonics or select_harmonics(tl, wl, f))
    tc = np.arange(grid) * T / grid
    om = _eval_fourier(cw, tc, f)
    om -= cw[0]                      # bias removed already; the motion has no mean rate
    th = _eval_fourier(cw, tc, f, integ=True)
    dsig = feedthrough_cancel(exp['y_on'], exp['y_off'])
    res = {}
    for j, ch in enumerate(CH):
        hj = harmonics or select_harmonics(exp['t_y'], dsig[:, j], f)
        cy = _fourier(exp['t_y'], dsig[:, j], f, hj)
        ym = _eval_fourier(cy, tc, f)
        lam_m = crest_trough(ym, T)
        if method == 'crest_trough':
            def cost(dn):
                return (crest_trough(sensor_model_cycle(th, om, dn, ch=ch), T) - lam_m) ** 2 * 1e12
        elif method == 'waveform':
            def cost(dn):
                g = project(sensor_model_cycle(th, om, dn, ch=ch), tc, f, hj)
                a = float(np.dot(g, ym) / np.dot(g, g))
                return float(np.sum((ym - a * g) ** 2)) / float(np.sum(ym ** 2))
        else:
            raise ValueError(f'method {method!r}: crest_trough or waveform')
        if dn_fixed is None:
            opt = minimize_scalar(cost, bounds=dn_bounds, method='bounded', options=dict(xatol=1e-10))
            dn = float(opt.x)
        else:
            dn = float(dn_fixed)
        yp = sensor_model_cycle(th, om, dn, ch=ch)
        if method == 'waveform':
            g = project(yp, tc, f, hj)
            eta = ETA_NOM * float(np.dot(g, ym) / np.dot(g, g))
        else:
            eta = ETA_NOM * float(np.ptp(ym) / np.ptp(yp))
        res[ch] = dict(D_n=dn, eta=eta, lam_meas=lam_m, lam_model=crest_trough(yp, T), harmonics=hj)
    return res


def lambda_vs_dn(exp, delay, bias, dns, ch='1A', harmonics=None, grid=720):
    """lambda of the model over a list of gaps (Fig. 3.12's feature), for the report."""
    f = exp['freq']
    T = 1.0 / f
    tl, wl = correct_ldv(exp['t_ldv'], exp['ldv'], delay, bias)
    cw = _fourier(tl, wl, f, harmonics or select_harmonics(tl, wl, f))
    tc = np.arange(grid) * T / grid
    om = _eval_fourier(cw, tc, f) - cw[0]
    th = _eval_fourier(cw, tc, f, integ=True)
    return [crest_trough(sensor_model_cycle(th, om, dn, ch=ch), T) for dn in dns]


# ---------------------------------------------------------------------------------------------
# (e) R, (f) Q
def zero_input_experiment(duration=0.005, temperature=22.9, seed=23, ldv_seed=9,
                          sensor_noise=SENSOR_NOISE, noise=1.0, plant=None):
    r = run(duration, np.zeros(int(round(duration / TS))), temperature=temperature, with_estimator=False,
            sensor=dict(noise_sigma=noise * sensor_noise, seed=seed, k_ft=K_FT), plant=plant_with_seed(plant, seed))
    ldv = LDV.measure(r['t'], r['truth_omega'], ldv_seed, noise=noise * LDV_NOISE)
    return dict(y=r['y'], ldv=ldv)


def ldv_bias_at_rest(zero):
    """The LDV's bias: its mean with the stage at rest (zero-input record)."""
    return float(np.mean(zero['ldv'])), float(np.var(zero['ldv'], ddof=1))


def identify_R(zero):
    """Per-channel variances of the zero-input record and their mean (the estimator's R)."""
    v = np.var(zero['y'], axis=0, ddof=1)
    return float(np.mean(v)), v


def model_steady_state(est, amp, freq, t):
    """theta, omega at t of the identified model's steady state under amp sin(2 pi f t)."""
    w = 2 * math.pi * freq
    g = est['b_c'] / complex(est['omega_n'] ** 2 - w * w, 2 * est['zeta'] * est['omega_n'] * w)
    z = amp * g * np.exp(1j * w * t)          # theta = Im(amp g e^{jwt})
    return float(z.imag), float((1j * w * z).imag)


def steady_state_init(est, exp, rel=0.02):
    """The estimator's initial a-priori state for a record that starts mid-motion (every bias
    on/off record does): the identified model's steady state under the record's drive, with a
    standard deviation of `rel` of it. Starting at rest (theta 0 +- 3 mrad) the first updates can
    overshoot beyond plate contact when the motion is larger than the design's (a device driven
    near its resonance)."""
    th0, om0 = model_steady_state(est, exp['amp'], exp['freq'], exp['t_y'][0])
    return dict(theta_init=th0, omega_init=om0, P_theta_init=(rel * th0) ** 2 + 1e-12,
                P_omega_init=(rel * om0) ** 2 + 1e-6)


def run_estimator_offline(u, y, params):
    """The StageEstimator FMU alone on recorded u, y (rows at t_k); outputs describe t_{k+1}."""
    outs = ['theta', 'omega', 'P_theta', 'P_omega', 'nis']
    out = np.empty((len(u), len(outs)))
    p = estimator_fmu_parameters(params, TS, 'case_a.ident.run_estimator_offline(params)')
    with Slave(fmu_path('StageEstimator'), 'offline', **p) as e:
        vr_in = [e.vr[n] for n in ['u_drive'] + ['y_' + c for c in CH]]
        vr_out = [e.vr[n] for n in outs]
        for k in range(len(u)):
            e.fmu.setReal(vr_in, [u[k], *y[k]])
            e.fmu.doStep(currentCommunicationPoint=k * TS, communicationStepSize=TS)
            out[k] = e.fmu.getReal(vr_out)
    return out


def identify_Q(exp, params, R_eff, delay, bias, ldv_var, skip=1250, bounds=(-12.0, 2.0), iters=14, record=0.1):
    """Q (input noise variance) by covariance matching of the a-priori error against the corrected
    LDV: mean((omega_LDV - omega_prior)^2) - var(LDV noise) = mean(P_omega^-), solved by bisection
    in log10 Q, on the first `record` seconds of the experiment (each bisection step runs the
    estimator over it). The estimator runs on the feedthrough-cancelled signal (noise variance
    R_eff = 2 R). If the filter's a-priori variance exceeds the realised one already at the lower
    bound (a process model that explains the plant to the LDV's noise level: our plant has no
    process noise, so with an exact model Q -> 0), Q is that bound and `at_bound` says so; likewise
    at the upper bound. Returns (Q, realised a-priori rms error with the LDV noise removed,
    filter rms, at_bound: None | 'lower' | 'upper')."""
    n = min(len(exp['u']), int(round(record / TS)))
    exp = {k: (v[:n] if isinstance(v, np.ndarray) and len(v) == len(exp['u']) else v) for k, v in exp.items()}
    from scipy.interpolate import CubicSpline
    dsig = feedthrough_cancel(exp['y_on'], exp['y_off'])
    tl, wl = correct_ldv(exp['t_ldv'], exp['ldv'], delay, bias)
    t_est = exp['t_y'] + TS
    # the estimate (smooth) is interpolated to the LDV's de-delayed sample instants, not the LDV
    # to the estimate's: interpolating between noisy samples would shrink the noise variance
    # (by 0.57 at the 0.31-sample fraction of a 6.9 us delay) and ldv_var would no longer apply
    ok = (tl >= t_est[skip]) & (tl <= t_est[-1])

    init = steady_state_init(params, exp)

    def gap(lq):
        out = run_estimator_offline(exp['u'], dsig, dict(params, Q=10 ** lq, R=R_eff, **init))
        est = CubicSpline(t_est, out[:, 1])(tl[ok])
        mse = float(np.mean((wl[ok] - est) ** 2)) - ldv_var
        return float(np.mean(out[skip:, 3])) - mse, mse, out
    lo, hi = bounds
    glo, mse, out = gap(lo)
    if glo > 0:
        return 10 ** lo, math.sqrt(max(mse, 0.0)), math.sqrt(float(np.mean(out[skip:, 3]))), 'lower'
    ghi, mse, out = gap(hi)
    if ghi < 0:
        return 10 ** hi, math.sqrt(max(mse, 0.0)), math.sqrt(float(np.mean(out[skip:, 3]))), 'upper'
    lq, _ = log_bisect(lambda m: gap(m)[:1], bounds, iters, lambda v: (v[0] > 0) == (glo > 0))
    g, mse, out = gap(lq)
    return 10 ** lq, math.sqrt(max(mse, 0.0)), math.sqrt(float(np.mean(out[skip:, 3]))), None


# ---------------------------------------------------------------------------------------------
def write_params(params, temperature, path=None):
    path = path or os.path.join(RESULTS, f'case_a_params_{temperature:g}.json')
    os.makedirs(os.path.dirname(path), exist_ok=True)
    with open(path, 'w') as fh:
        json.dump(params, fh, indent=1, sort_keys=True)
    return path


def load_params(path):
    """The estimator's FMU parameters from a parameter file (pass to case_a.cosim.run(estimator=)):
    every ESTIMATOR_KEYS; a missing file or key is a MissingIdentification naming it."""
    p = identification.read(path, 'run the case A identification first (case_a.ident.identify, '
                                  'or ./run report)')
    identification.require(p, ESTIMATOR_KEYS, path)
    return {k: p[k] for k in ESTIMATOR_KEYS}


# ---------------------------------------------------------------------------------------------
def experiments(temperature=22.9, ft_record=0.4, sweep_kw=None, plant=None, noise=1.0):
    """The identification's experiments at one temperature, run on the plant as a laboratory runs
    them (training records only; the seeds of the test records used elsewhere differ): the zero-
    input record, the ring-down, then the bias on/off pair DETUNING below the ring-down's
    frequency and the stepped sine about it (the settings each chose are in its 'settings').
    `noise` scales every noise of the simulated instruments (sensor and LDV) against the
    documented levels. Returns dict(zero, ring, ft, sweep) of experiment dicts."""
    zero = zero_input_experiment(temperature=temperature, noise=noise, plant=plant)
    ldv_bias, _ = ldv_bias_at_rest(zero)
    ring = ringdown_experiment(temperature=temperature, plant=plant, noise=noise)
    f_ring = ringdown_frequency(ring, ldv_bias)
    exp = feedthrough_experiment(temperature=temperature, record=ft_record, freq=drive_frequency(f_ring),
                                 plant=plant, noise=noise)
    skw = dict(freqs=sweep_frequencies(f_ring), settle_first=0.1, settle=0.075, window=0.02)
    skw.update(sweep_kw or {})
    sw = sweep_experiment(temperature=temperature, plant=plant, noise=noise, **skw)
    return dict(zero=zero, ring=ring, ft=exp, sweep=sw, temperature=temperature)


def identify(temperature=22.9, ft_record=0.4, sweep_kw=None, plant=None, write=True, verbose=True, noise=1.0):
    """The whole procedure at one temperature: `experiments`, then `identify_from` them.
    Returns (estimator parameters, report dict)."""
    ex = experiments(temperature, ft_record=ft_record, sweep_kw=sweep_kw, plant=plant, noise=noise)
    return identify_from(ex, write=write, verbose=verbose)


def identify_from(ex, write=True, verbose=True):
    """The identification from the records of `experiments` (or of a record folder,
    case_a.recorded.from_records): every step reads only measured channels and the experiments'
    settings. Returns (estimator parameters, report dict)."""
    temperature = ex['temperature']
    zero, exp, sw = ex['zero'], ex['ft'], ex['sweep']
    R, R_ch = identify_R(zero)
    ldv_bias, ldv_var = ldv_bias_at_rest(zero)
    f_ring = ringdown_frequency(ex['ring'], ldv_bias)
    dsig = feedthrough_cancel(exp['y_on'], exp['y_off'])
    delay, bias_corr, _ = find_delay_bias(exp['t_ldv'], exp['ldv'], exp['t_y'], dsig[:, 0] - dsig[:, 2])
    skw = sw['settings']
    Om, Y = mobility_points(sw, delay, ldv_bias)
    wn_c, zeta_c, bc_c, _, _ = circle_fit(Om, Y)
    wn, zeta, bc, oe_rms = refine_output_error(sw, delay, ldv_bias, wn_c, zeta_c)
    gg = identify_gap_gain(exp, delay, ldv_bias)
    params = dict(omega_n=wn, zeta=zeta, b_c=bc, R=R)
    for c in CH:
        params[f'D_n_{c}'] = gg[c]['D_n']
        params[f'eta_{c}'] = gg[c]['eta']
    Q, e_rms, p_rms, q_bound = identify_Q(exp, params, 2 * R, delay, ldv_bias, ldv_var)
    params['Q'] = Q
    rep = dict(temperature=temperature, circle_fit=dict(omega_n=wn_c, zeta=zeta_c, b_c=bc_c), output_error_rms=oe_rms,
               mobility=dict(Omega=list(map(float, Om)), re=list(map(float, Y.real)), im=list(map(float, Y.imag))),
               f_ringdown=f_ring, f_drive=exp['freq'], sweep_Hz=list(skw['freqs']), ldv_delay=delay, ldv_bias=ldv_bias, ldv_bias_corr=bias_corr,
               ldv_noise_var=ldv_var, R_per_channel=list(map(float, R_ch)),
               lambda_meas={c: gg[c]['lam_meas'] for c in CH}, harmonics={c: gg[c]['harmonics'] for c in CH},
               Q_prior_error_rms=e_rms, Q_filter_rms=p_rms, Q_at_bound=q_bound)
    if write:
        rep['path'] = write_params(dict(params, temperature=temperature, report=rep), temperature)
    if verbose:
        print(format_report(params, rep))
    return params, rep


def evaluate(params, temperature=22.9, record=0.04, seed=101, ldv_seed=102, skip=1250, plant=None, noise=1.0,
             freq=F_DRIVE):
    """Test set: a fresh bias on/off record (other noise seeds) at the drive frequency `freq` (the
    identification's 'f_drive' on a device), the estimator offline on the feedthrough-cancelled
    signal (R_eff = 2 R) from the identified model's steady state (steady_state_init), compared
    with the plant's true omega. Returns dict(rmse, alpha, beta, amp) over the record after `skip`
    samples of convergence."""
    exp = feedthrough_experiment(temperature=temperature, record=record, seed=seed, ldv_seed=ldv_seed,
                                 plant=plant, noise=noise, freq=freq)
    dsig = feedthrough_cancel(exp['y_on'], exp['y_off'])
    out = run_estimator_offline(exp['u'], dsig, dict(params, R=2 * params['R'], **steady_state_init(params, exp)))
    truth = exp['truth_omega'][skip:]          # x(t_{k+1}), what output k describes
    est = out[skip:, 1]
    A = np.column_stack([truth, np.ones(len(truth))])
    (alpha, beta), *_ = np.linalg.lstsq(A, est, rcond=None)
    return dict(rmse=float(np.sqrt(np.mean((truth - est) ** 2))), alpha=float(alpha), beta=float(beta),
                amp=float(np.max(np.abs(truth))), exp=exp, out=out)


def format_report(params, rep):
    T = rep['temperature']
    tr = TRUE_FOR_REPORT
    rows = [('omega_n/2pi [Hz]', params['omega_n'] / 2 / math.pi, tr['omega_n'] / 2 / math.pi),
            ('zeta', params['zeta'], tr['zeta']), ('b_c [rad/s^2/V]', params['b_c'], tr['b_c']),
            ('LDV delay [us]', rep['ldv_delay'] * 1e6, tr['ldv_delay'] * 1e6),
            ('LDV bias [rad/s]', rep['ldv_bias'], tr['ldv_bias'])]
    for c in CH:
        rows.append((f'D_n_{c} [um]', params[f'D_n_{c}'] * 1e6, true_dn(T) * 1e6))
    for c in CH:
        rows.append((f'eta_{c} [1e7]', params[f'eta_{c}'] / 1e7, tr['eta'] / 1e7))
    rows.append(('R [V^2]', params['R'], SENSOR_NOISE ** 2))
    out = [f'case A identification at {T} C (identified | true | error)']
    if 'circle_fit' in rep:
        c = rep['circle_fit']
        out.append(f"  circle fit (start of the output-error fit): f_n {c['omega_n'] / 2 / math.pi:.3f} Hz "
                   f"({100 * (c['omega_n'] / tr['omega_n'] - 1):+.3f} %), zeta {c['zeta']:.6f} "
                   f"({100 * (c['zeta'] / tr['zeta'] - 1):+.3f} %), b_c {c['b_c']:.1f} ({100 * (c['b_c'] / tr['b_c'] - 1):+.3f} %); "
                   f"output-error residual {rep['output_error_rms']:.4f} rad/s")
    if 'f_ringdown' in rep:
        out.append(f"  ring-down {rep['f_ringdown']:.2f} Hz -> stepped sine {rep['sweep_Hz'][0]}-{rep['sweep_Hz'][-1]} Hz")
    for name, a, b in rows:
        out.append(f'  {name:18s} {a:14.6g} {b:14.6g} {100 * (a - b) / b:+8.3f} %')
    out.append(f"  Q [V^2]            {params['Q']:14.6g}   (a-priori omega error rms {rep['Q_prior_error_rms']:.4f} "
               f"rad/s, filter {rep['Q_filter_rms']:.4f}"
               + (f"; at the {rep['Q_at_bound']} bound of the search" if rep.get('Q_at_bound') else '') + ')')
    out.append('  lambda [us]: ' + ', '.join(f'{c} {1e6 * v:.3f}' for c, v in rep['lambda_meas'].items()))
    return '\n'.join(out)
