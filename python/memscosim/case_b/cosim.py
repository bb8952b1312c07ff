"""Case B coupled co-simulation master (SPEC §2, §5; dissertation §4.4.1) through fmpy:

    drive V(t) -> MicroScannerPlant (model = scanner_ch4; v_drive, dv_drive)
               -> CombSensor (theta, omega, v_drive, dv_drive)  -> y_cap
               -> ThresholdEstimator x N (v_drive, y_cap): e.g. hybrid = false (EKF) and true (HYB),
                  each with jacobian = 1 (Table 4.1's pseudo-linear y_cap row) or 2 (the full Jacobian)

The power-cut-off experiment (section 4.4.1): 0-60 V, V = 30 + 30 sin(phi), phi = 2 pi int f dt,
f swept 1600 -> 1258 Hz at 95 Hz/s, held 0.2 s at 1258 Hz (the stabilised motion, ~0.16 rad,
mjcf/scanner_ch4/README.md), then V = 0 with the sensing bias kept and 80 ms of free oscillation
recorded at 500 kHz. On a fabricated device (`memscosim.devices`) the sweep's frequencies are scaled
by the device's free frequency over the design's, both measured by a short ring-down
(`frequency_scale`): the schedule is the design's, found on the device as a lab would. The sweep is driven with communication steps of 20 us and a first-order hold
of the drive (dv_drive; the plant integrates at its own 0.2 us inside); it is run once per plant
seed and its end state is kept as a serialised FMU state (fmi2SerializeFMUstate), cached in
build/results. Each trial restores that state, keeps driving for a trial-specific extra time
(so that the cut falls at a different phase of the motion and the drive) with h = Ts, cuts the
drive, and records; trials differ in that extra time and in the sensor's noise seed. (Thermal
noise of the plant is ~1e-8 rad: trial-to-trial variation in the laboratory comes from the cut
and the sensing noise, which is what is varied here.)

Timing convention at communication point t_k (h = Ts = 2 us), as in case A:
  1. v_k, dv_k at t_k; 2. the plant's outputs are x(t_k); 3. the sensor is set with x(t_k), v_k,
  dv_k and read: y(t_k); 4. each estimator gets v_k, y(t_k) and is stepped: its outputs describe
  t_{k+1} (a priori); 5. the plant gets v_k, dv_k and is stepped.
Record arrays: truth theta/omega[k] = x(t_k), y[k] = y(t_k), est[k] = estimate at t_{k+1}, so the
estimate aligned with the truth is est[k - 1] vs truth[k] (`aligned`).

The PSD reference (section 4.4.1, SPEC §5.5) is simulated from the truth with our documented
choices: theta_PSD(t) = theta(t - 0.114 ms) (linear interpolation) + 0.2 mrad bias + white noise
0.1 mrad per sample (`PSD`, a memscosim.instruments.Reference).
"""
import hashlib
import math
import os

import numpy as np

from .. import RESULTS, devices, fmu_path
from ..instruments import DRIVE_AMPLIFIER, Reference
from ..slave import Slave

TS = 2e-6
FS = 1.0 / TS
RECORD = 80e-3                 # free oscillation recorded after the cut
SEGMENTS = 4
F_START, F_HOLD, RATE, HOLD = 1600.0, 1258.0, 95.0, 0.2
H_SWEEP = 2e-5
PRE = 0.4e-3                   # recorded before the cut (the PSD delay needs the past)

#: the estimator's own family (CombSensor FMU parameters): a Gaussian comb without feedthrough.
#: theta0 = 0.1 rad, C0 = 1.7 pF give a power SNR (mean y_clean^2 / sigma_n^2 per 20 ms segment)
#: of about 85 / 24 / 4.5 / 0.7 after the cut from 0.16 rad (the dissertation: 85/22/5/1). The
#: truth of Table 4.3 is SENSOR below, not this: this is the side study "the truth in the
#: estimator's family" and the parametric studies' sensor.
SENSOR_GAUSSIAN = dict(profile=1, C0=1.7e-12, theta0=0.1, Cb=5e-12, theta_th=0.0037, R_s=10e6, V_bias=10.0,
                       k_ft=0.0, noise_sigma=0.0435)
#: the truth of Table 4.3, richer than the estimator's Gaussian (SPEC §7): comb fingers with linear
#: capacitance flanks and a rounded maximum, the logistic gain of Eq. 74 (profile 2), N_theta =
#: 70 /rad (core ~57 mrad), N_g for a first-segment power SNR of 85 (85/21/4/0.7); and a drive
#: feedthrough k_ft = R_s * C_ft with C_ft = 1 fF of stray capacitance between the drive and the
#: sense lines (our choice): 2.4 mV at the driven motion's dV/dt (PLANT: the drive amplifier).
SENSOR = dict(SENSOR_GAUSSIAN, profile=2, N_g=0.0026468576196322135, N_theta=70.0, k_ft=1e-8)
#: the plant, with the drive amplifier of section 4.4.1 (`instruments.DRIVE_AMPLIFIER`): the power
#: cut decays with its tau = 0.16 us, shorter than one 2 us sample, so the feedthrough shows in
#: y_cap while the drive runs and not after the cut (tests/test_case_b_cosim.py measures both)
PLANT = dict(model='scanner_ch4', V_bias=10.0, T_noise=300.0, **DRIVE_AMPLIFIER)
#: the simulated PSD reference (module doc)
PSD = Reference(delay=0.114e-3, bias=2e-4, noise=1e-4)
PSD_DELAY, PSD_BIAS, PSD_NOISE = PSD.delay, PSD.bias, PSD.noise
EST_OUT = ['theta', 'omega', 'P_theta', 'P_omega', 'threshold_time', 'threshold_angle', 'dog_response']


def frequency_scale():
    """The device's free frequency over the design's (`devices.frequency_scale`: a 1 mrad ring-down
    of ~16 periods, sensing bias on, no drive, no thermal noise): the drive schedule of the
    power-cut-off experiment, designed for the design device, is scaled by it so that the
    parametric resonance is found on a fabricated device too (exactly 1 on the design)."""
    return devices.frequency_scale(dict(PLANT, T_noise=0.0, theta_start=1e-3), 2e-6, 12500)


#: the hold frequency's trims an operator tries, in this order, when the scanner does not stay
#: locked in the parametric resonance at the end of the hold (the scaled schedule follows the
#: device's small-amplitude frequency; its large-amplitude tongue can sit a percent off:
#: device 13 of the population locks only 1 % higher), and the amplitude that counts as locked
LOCK_TRIMS = (1.0, 1.005, 1.01, 1.015, 1.02, 0.995, 0.99)
LOCK_MIN = 0.05
_TRIM = {}


def lock_trim():
    """The trim `hold_state` found for this device (1 until it ran; exactly 1 on the design)."""
    return _TRIM.get(devices.key(), 1.0)


def schedule():
    """(f_start, f_hold, rate, hold) of this device's drive: the design's F_START, F_HOLD, RATE
    scaled by `frequency_scale` and the device's `lock_trim` (the sweep keeps its duration), HOLD
    as designed."""
    s = frequency_scale() * lock_trim()
    return F_START * s, F_HOLD * s, RATE * s, HOLD


def sweep_schedule():
    """(t_end_sweep, t_hold_end) of the drive schedule."""
    f_start, f_hold, rate, hold = schedule()
    t1 = (f_start - f_hold) / rate
    return t1, t1 + hold


def drive_phase(t):
    """phi(t) = 2 pi int_0^t f: f falls linearly from f_start at rate until f_hold, then holds."""
    f_start, f_hold, rate, _ = schedule()
    t1, _ = sweep_schedule()
    if t <= t1:
        return 2 * math.pi * (f_start * t - 0.5 * rate * t * t)
    return 2 * math.pi * (f_start * t1 - 0.5 * rate * t1 * t1 + f_hold * (t - t1))


def drive(t):
    """V(t) = 30 + 30 sin(phi(t)) [V] while driven."""
    return 30.0 + 30.0 * math.sin(drive_phase(t))


def _state_path(seed):
    key = f'lock {LOCK_TRIMS} {LOCK_MIN},{F_START},{F_HOLD},{RATE},{HOLD},{H_SWEEP},{PLANT},{seed}' + (
        f',device {devices.key()} scale {frequency_scale()!r}' if devices.key() else '')
    digest = hashlib.sha1((key + str(os.path.getmtime(fmu_path('MicroScannerPlant')))).encode()).hexdigest()[:12]
    return os.path.join(RESULTS, f'case_b_hold_state_{digest}.bin')


def _sweep_and_hold(seed):
    """The plant through this schedule's sweep and hold: (state bytes, t_hold_end, the largest
    |theta| over the hold's last 10 ms - what the operator sees on the reference)."""
    _, t_end = sweep_schedule()
    n = int(round(t_end / H_SWEEP))
    tail = n - int(round(0.01 / H_SWEEP))
    peak = 0.0
    with Slave(fmu_path('MicroScannerPlant'), 'plant', seed=seed, **PLANT) as pl:
        f = pl.fmu
        vr_in = [pl.vr['v_drive'], pl.vr['dv_drive']]
        vr_th = [pl.vr['theta']]
        v0 = drive(0.0)
        for k in range(n):
            v1 = drive((k + 1) * H_SWEEP)
            f.setReal(vr_in, [v0, (v1 - v0) / H_SWEEP])
            f.doStep(currentCommunicationPoint=k * H_SWEEP, communicationStepSize=H_SWEEP)
            if k >= tail:
                peak = max(peak, abs(f.getReal(vr_th)[0]))
            v0 = v1
        data = bytes(f.serializeFMUstate(f.getFMUstate()))
    return data, n * H_SWEEP, peak


def hold_state(seed=1, cache=True):
    """The plant driven through the sweep and the hold (to t_hold_end), as serialised FMU state
    bytes, and t_hold_end. If the scanner is not locked at the end of the hold (|theta| below
    LOCK_MIN over its last 10 ms), the hold frequency is trimmed by LOCK_TRIMS in turn, as an
    operator does; the trim found is the device's `lock_trim` from then on (a RuntimeError names
    the amplitudes if none locks). Cached in build/results keyed by the schedule, the seed, the
    fabricated device (`memscosim.devices`) and the plant FMU's mtime (the file holds the trim)."""
    path = _state_path(seed)
    key = devices.key()
    if cache and os.path.exists(path):
        blob = open(path, 'rb').read()
        _TRIM[key] = float(np.frombuffer(blob[:8], '<f8')[0])
        return blob[8:], sweep_schedule()[1]
    seen = []
    for trim in LOCK_TRIMS:
        _TRIM[key] = trim
        data, t_end, peak = _sweep_and_hold(seed)
        seen.append((trim, peak))
        if peak >= LOCK_MIN:
            break
    else:
        _TRIM.pop(key, None)
        raise RuntimeError('the drive does not lock the parametric resonance on this device: |theta| at the end of the '
                           'hold ' + ', '.join(f'{p:.3g} rad (hold frequency x{t})' for t, p in seen) +
                           f', below {LOCK_MIN} rad')
    if cache:
        os.makedirs(RESULTS, exist_ok=True)
        tmp = path + '.tmp'
        with open(tmp, 'wb') as fh:
            fh.write(np.array([trim], '<f8').tobytes() + data)
        os.replace(tmp, path)
    return data, t_end


def trial_offset(trial):
    """Extra driven time before the cut of trial i [s]: a golden-ratio sequence over one drive
    period pair (1.6 ms), so the cut phases are spread evenly."""
    frac = (trial * 0.6180339887498949) % 1.0
    return 0.5e-3 + frac * 2.0 / schedule()[1]


def run_trial(trial, estimators=(), sensor_seed=None, state=None, record=RECORD, sensor=None, plant_seed=1):
    """One power-cut-off trial through the chain. `estimators`: list of ThresholdEstimator
    parameter dicts (each one instance, started at the cut; theta_init/omega_init may be callables
    of the reference record, see `init_from_reference`). Returns dict of arrays on the grid
    t_k = t_cut + (k - n_pre) Ts: t, v, truth_theta, truth_omega, y, psd and for each estimator
    est[i] (N x len(EST_OUT), at t_{k+1}, NaN before the cut), events[i] (bool), count[i]."""
    if state is None:
        state, t_hold = hold_state(plant_seed)
    else:
        state, t_hold = state
    sen_p = dict(SENSOR)
    sen_p.update(sensor or {})
    sen_p['seed'] = 1000 + trial if sensor_seed is None else sensor_seed
    t_cut_local = trial_offset(trial)              # after t_hold
    n_drive = int(round(t_cut_local / TS))
    n_pre = int(round(PRE / TS))
    n_rec = int(round(record / TS))
    n_total = n_drive + n_rec
    t_cut = t_hold + n_drive * TS
    first = n_drive - n_pre
    N = n_pre + n_rec
    th = np.empty(N)
    om = np.empty(N)
    y = np.empty(N)
    v_rec = np.empty(N)
    pl = Slave(fmu_path('MicroScannerPlant'), 'plant', seed=plant_seed, **PLANT)
    se = Slave(fmu_path('CombSensor'), 'sensor', start_time=t_hold + first * TS, **sen_p)
    ests = []
    try:
        pf, sf = pl.fmu, se.fmu
        pf.setFMUstate(pf.deSerializeFMUstate(state))
        vr_pl_in = [pl.vr['v_drive'], pl.vr['dv_drive']]
        vr_pl_out = [pl.vr['theta'], pl.vr['omega']]
        vr_se_in = [se.vr[k] for k in ('theta', 'omega', 'v_drive', 'dv_drive')]
        # a plant without our amplifier outputs (a brought FMU): its electrodes get the command
        vr_amp = [pl.vr['v_amp'], pl.vr['dv_amp']] if 'dv_amp' in pl.vr else None
        vr_se_out = [se.vr['y_cap']]
        x = pf.getReal(vr_pl_out)
        est_out = [None] * len(estimators)
        ev = [None] * len(estimators)
        cnt = [None] * len(estimators)
        for k in range(n_total):
            t = t_hold + k * TS
            if k < n_drive:
                v0, v1 = drive(t), drive(t + TS)
                dv = (v1 - v0) / TS
            else:
                v0, dv = 0.0, 0.0
            if k == n_drive:
                # the cut: the estimators start here (their parameters may come from the reference)
                for i, p in enumerate(estimators):
                    ests.append(Slave(fmu_path('ThresholdEstimator'), f'est{i}', start_time=t_cut, **p))
                    est_out[i] = np.full((n_rec, len(EST_OUT)), np.nan)
                    ev[i] = np.zeros(n_rec, bool)
                    cnt[i] = np.zeros(n_rec, int)
                vr_es_in = [[e.vr['v_drive'], e.vr['y_cap']] for e in ests]
                vr_es_out = [[e.vr[n] for n in EST_OUT] for e in ests]
                vr_ev = [[e.vr['threshold_event']] for e in ests]
                vr_cnt = [[e.vr['threshold_count']] for e in ests]
            j = k - first
            # the sensor's feedthrough sees the electrodes' voltage (the amplifier's output) and its
            # rate at t_k as the previous step left them (read before the new command is set: the
            # sample at t_k sees the electrodes before the command's update reaches them)
            if k >= first or k >= n_drive:
                va, dva = pf.getReal(vr_amp) if vr_amp else (v0, dv)
                sf.setReal(vr_se_in, [x[0], x[1], va, dva])
                yk = sf.getReal(vr_se_out)[0]
                sf.doStep(currentCommunicationPoint=t, communicationStepSize=TS)
                th[j], om[j], y[j], v_rec[j] = x[0], x[1], yk, v0
            if k >= n_drive:
                r = k - n_drive
                for i, e in enumerate(ests):
                    ef = e.fmu
                    ef.setReal(vr_es_in[i], [v0, yk])
                    ef.doStep(currentCommunicationPoint=t, communicationStepSize=TS)
                    est_out[i][r] = ef.getReal(vr_es_out[i])
                    ev[i][r] = ef.getBoolean(vr_ev[i])[0]
                    cnt[i][r] = ef.getInteger(vr_cnt[i])[0]
            pf.setReal(vr_pl_in, [v0, dv])
            pf.doStep(currentCommunicationPoint=t, communicationStepSize=TS)
            x = pf.getReal(vr_pl_out)
    finally:
        for s in [pl, se] + ests:
            s.close()
    t = t_cut + (np.arange(N) - n_pre) * TS
    pad = lambda a: np.concatenate([np.full((n_pre,) + a.shape[1:], np.nan if a.dtype.kind == 'f' else 0, a.dtype), a])
    out = dict(t=t, t_cut=t_cut, n_pre=n_pre, v=v_rec, truth_theta=th, truth_omega=om, y=y,
               psd=PSD.measure(t, th, 5000 + trial), trial=trial, sensor_seed=sen_p['seed'],
               est=[pad(a) for a in est_out if a is not None], events=[pad(a) for a in ev if a is not None],
               count=[pad(a) for a in cnt if a is not None])
    return out


def after_cut(rec, key):
    """The part of rec[key] from the cut on."""
    return rec[key][rec['n_pre']:]


def aligned(rec, i):
    """(truth theta at t_k, estimate of estimator i for t_k) for the samples after the cut
    (est[k-1] describes t_k; the first sample's estimate is the initial one, not recorded)."""
    n0 = rec['n_pre']
    return rec['truth_theta'][n0 + 1:], rec['est'][i][n0:-1, 0]


def clean_y(theta, omega, sensor=None):
    """The noise-free y_cap = -R_s V_bias dC_s/dtheta omega of the truth circuit (profile 1
    Gaussian, 2 logistic gain N_g (sigma(N_theta x) - 1/2))."""
    p = dict(SENSOR)
    p.update(sensor or {})
    x = np.asarray(theta) - p['theta_th']
    if p['profile'] == 2:
        return 0.5 * p['N_g'] * np.tanh(0.5 * p['N_theta'] * x) * np.asarray(omega)
    u = x / p['theta0']
    dc = -2.0 * u / p['theta0'] * p['C0'] * np.exp(-u * u)
    return -p['R_s'] * p['V_bias'] * dc * np.asarray(omega)


def segment_snr(rec, sensor=None):
    """Power SNR per segment: mean(y_clean^2) / sigma_n^2 over each quarter of the record."""
    p = dict(SENSOR)
    p.update(sensor or {})
    yc = clean_y(after_cut(rec, 'truth_theta'), after_cut(rec, 'truth_omega'), sensor)
    q = len(yc) // SEGMENTS
    return [float(np.mean(yc[s * q:(s + 1) * q] ** 2) / p['noise_sigma'] ** 2) for s in range(SEGMENTS)]


def run_estimator(params, v, y, t0, name='replay', outputs=EST_OUT):
    """One ThresholdEstimator through fmpy over the inputs v, y (sample k at t0 + k Ts, one
    communication step each; Ts = params['Ts'], default TS). Returns (the Real `outputs` after
    each step, N x len(outputs), at t_{k+1}; threshold_event; threshold_count)."""
    ts = params.get('Ts', TS)
    n = len(y)
    out = np.empty((n, len(outputs)))
    ev = np.zeros(n, bool)
    cnt = np.zeros(n, int)
    with Slave(fmu_path('ThresholdEstimator'), name, start_time=t0, **params) as e:
        f = e.fmu
        vin = [e.vr['v_drive'], e.vr['y_cap']]
        vout = [e.vr[k] for k in outputs]
        vev, vcnt = [e.vr['threshold_event']], [e.vr['threshold_count']]
        for k in range(n):
            f.setReal(vin, [float(v[k]), float(y[k])])
            f.doStep(currentCommunicationPoint=t0 + k * ts, communicationStepSize=ts)
            out[k] = f.getReal(vout)
            ev[k] = f.getBoolean(vev)[0]
            cnt[k] = f.getInteger(vcnt)[0]
    return out, ev, cnt


def replay(rec, params, name='replay'):
    """Runs one ThresholdEstimator over a recorded trial's inputs (v, y after the cut) through
    fmpy: the estimator has no feedback to the plant, so this is the same as running it in the
    chain (tested). Returns (est N x len(EST_OUT) at t_{k+1}, events, counts) laid out as the
    record (NaN / 0 before the cut)."""
    out, ev, cnt = run_estimator(params, after_cut(rec, 'v'), after_cut(rec, 'y'), rec['t_cut'], name)
    n0 = rec['n_pre']
    return (np.concatenate([np.full((n0, len(EST_OUT)), np.nan), out]), np.concatenate([np.zeros(n0, bool), ev]),
            np.concatenate([np.zeros(n0, int), cnt]))


def detector_params(ts, width, sigma, floor):
    """ThresholdEstimator parameters that make it the DOG crossing detector alone (Rust,
    fmu_estimator::estimation::dog: the streaming box-cascade kernel, non-maximum suppression with
    look-behind w/2 and refractory time, detection floor, parabolic sub-sample refinement) at
    sample period ts: hybrid = false fuses nothing, and the filter beside it (exact
    discretisation, started at rest, measurement variance 1e12 V^2) stays at rest whatever y is,
    so that no signal can make it fail; its outputs are not used."""
    return dict(Ts=ts, dog_width=int(width), dog_sigma=float(sigma), dog_min_response=float(floor), hybrid=False,
                discretisation=2, R_cap=1e12, Q_omega=0.0)


def detector_kernel(ts, width, sigma):
    """The kernel g of the detector of `detector_params(ts, width, sigma, .)` as the FMU realises
    it (R[c] = sum_o g[o] y[c - o]): its dog_response to a unit impulse placed after the kernel
    has filled (the input quantum is a power of two: the taps are exact)."""
    n = 2 * int(width) + 1
    y = np.zeros(n)
    y[int(width)] = 1.0
    out, _, _ = run_estimator(detector_params(ts, width, sigma, 1e300), np.zeros(n), y, 0.0, 'kernel',
                              outputs=('dog_response',))
    r = out[:, 0]
    nz = np.nonzero(r)[0]
    return r[nz[0]:nz[-1] + 1]


def detect(y, params, name='detector'):
    """The crossings the ThresholdEstimator's detector reports on a record y (sample k at k Ts, no
    drive), e.g. with `detector_params`: their sub-sample instants [s] (threshold_time at each
    threshold_event; one at most per sample), in order."""
    out, ev, _ = run_estimator(params, np.zeros(len(y)), y, 0.0, name, outputs=('threshold_time',))
    return out[ev, 0]
