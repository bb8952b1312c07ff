"""Case C co-simulation master (SPEC §2, §6; dissertation ch. 5) through fmpy:

    drive V_dr(t) = 30 + 30 sin phi(t)  (0-60 V, phi' = 2 pi f(t), f piecewise linear in t)
      -> MicroScannerPlant (model=scanner_ch5, V_carrier = the carrier amplitude)  -> theta, omega
      -> AmdmCircuit (the plant's truth profile, carrier V_c0 at 500 kHz, noise)    -> y_cap
      -> ScannerEstimator (EKF and/or UKF; v_drive, y_cap)                            -> estimates

Timing convention at communication point t_k = t0 + k*Ts (Ts = 1e-7 s, the 10 MHz DAQ):
  1. v_k, dv_k of the drive at t_k;
  2. the plant's outputs describe theta(t_k), omega(t_k) (its state after the previous step);
  3. the circuit's y_cap describes t_k (the output of its previous step, which integrated the
     chain over [t_{k-1}, t_k] with the plant's state at t_{k-1} extrapolated by its rate);
  4. each estimator is given (v_k, y_k) (and theta_ref = theta(t_k) for the per-period scoring of
     the truth by the same code) and stepped: its outputs describe t_{k+1};
  5. the circuit is given (theta_k, omega_k, v_k, dv_k) and stepped to t_{k+1}; the plant is given
     (v_k, dv_k) (first-order hold) and stepped to t_{k+1} (MuJoCo at 1e-8 s inside).
A record (the plant + circuit part, which does not depend on the estimators) holds row k at t_k:
t, v, dv, y, theta, omega. Estimators replayed on a record (`replay`) see exactly the inputs
they would have seen in the coupled run: the chain has no feedback, so replaying is the same
computation, and it is how the studies reuse one plant trajectory.

The climb to the locked parametric resonance (sweep down from 31.75 kHz, SPEC §6.1, mjcf/
scanner_ch5/README.md) is done once per (carrier, seed) and process: the plant's FMU state at its
end is serialised (fmi2SerializeFMUstate) and every experiment restores it (`climbed_plant`).
"""
import math

import numpy as np
from fmpy.fmi1 import FMICallException  # noqa: F401 (re-exported: a refused fmi2DoStep)

from .. import devices, fmu_path
from ..instruments import DRIVE_AMPLIFIER
from ..plants import Profile, load, numeric
from ..slave import Slave

TS = 1e-7                      # 10 MHz
V_DR0 = 30.0                   # Table 5.1: 0-60 V unipolar
F_CARRIER = 500e3
V_CARRIER = 6.0                # Table 5.1
V_BIAS_RINGDOWN = 23.76        # Table 5.1
BAND = (31.10e3, 31.15e3)      # Table 5.1, the steady-state sweep
#: the climb: 1 mrad start, 0-60 V swept down 31.75 -> 31.15 kHz in 45 ms, -> 31.10 kHz in 20 ms
#: (tests/test_plants.py's shortened climb, locked through the band)
CLIMB = ((0.0, 31750.0), (0.045, 31150.0), (0.065, 31100.0))
CLIMB_H = 5e-7                 # communication step of the climb (plant alone, first-order hold)
EST_OUT = ('theta', 'omega', 'P_theta', 'P_omega', 'theta_delayed', 'omega_delayed', 't_delayed', 'nis',
           'amplitude_deg', 'phase_deg', 'period_t_peak', 'ref_amplitude_deg', 'ref_phase_deg', 'ref_period_t_peak')
EST_INT = ('period_count', 'ref_period_count', 'cholesky_repairs', 'joseph_repairs', 'ekf_fallbacks')


# ---- drive -----------------------------------------------------------------------------------
def frequency_scale():
    """The device's free frequency over the design's (`devices.frequency_scale`: a 1 mrad ring-down
    of ~16 periods, no drive, no carrier, no thermal noise): every drive schedule of the case (the
    climb, the band, the sweeps), designed for the design device, is scaled by it so that the
    parametric lock is found on a fabricated device too (exactly 1 on the design)."""
    return devices.frequency_scale(dict(model='scanner_ch5', theta_start=1e-3, T_noise=0.0), 1e-7, 10500)


def band():
    """Table 5.1's steady-state band on this device (`frequency_scale`)."""
    s = frequency_scale()
    return BAND[0] * s, BAND[1] * s


class Schedule:
    """Drive frequency f(t), piecewise linear through the knots (t_i, f_i) (constant after the
    last), and its exact phase phi(t) = 2 pi int_0^t f. The knots are the design device's: on a
    fabricated device (`memscosim.devices`) every f_i is scaled by `frequency_scale`."""

    def __init__(self, knots, t_offset=0.0, phase0=0.0):
        self.t = np.array([k[0] for k in knots], float) + t_offset
        self.f = np.array([k[1] for k in knots], float) * frequency_scale()
        self.phase0 = phase0
        # phase at each knot
        ph = [phase0]
        for i in range(1, len(self.t)):
            dt = self.t[i] - self.t[i - 1]
            ph.append(ph[-1] + 2 * math.pi * dt * 0.5 * (self.f[i] + self.f[i - 1]))
        self.ph = np.array(ph)

    def freq(self, t):
        return float(np.interp(t, self.t, self.f))

    def phase(self, t):
        i = int(np.searchsorted(self.t, t, side='right')) - 1
        i = min(max(i, 0), len(self.t) - 1)
        dt = t - self.t[i]
        if i + 1 < len(self.t):
            slope = (self.f[i + 1] - self.f[i]) / (self.t[i + 1] - self.t[i])
        else:
            slope = 0.0
        return self.ph[i] + 2 * math.pi * (self.f[i] * dt + 0.5 * slope * dt * dt)

    def end_phase(self):
        return float(self.ph[-1])

    def drive(self, t, amp=V_DR0):
        """(v, dv/dt) of V_dr = amp + amp sin phi."""
        p = self.phase(t)
        return amp + amp * math.sin(p), amp * math.cos(p) * 2 * math.pi * self.freq(t)

    def drive_array(self, t, amp=V_DR0):
        t = np.asarray(t, float)
        i = np.clip(np.searchsorted(self.t, t, side='right') - 1, 0, len(self.t) - 1)
        slope = np.zeros(len(self.t))
        slope[:-1] = np.diff(self.f) / np.diff(self.t)
        dt = t - self.t[i]
        p = self.ph[i] + 2 * math.pi * (self.f[i] * dt + 0.5 * slope[i] * dt * dt)
        f = self.f[i] + slope[i] * dt
        return amp + amp * np.sin(p), amp * np.cos(p) * 2 * math.pi * f


# ---- the plant's truth (for the circuit, which is hardware, and for scoring only) ------------
def truth_profile():
    """The scanner_ch5 truth capacitance (MJCF numerics): Profile with .terms [(C, centre, w)], .cb."""
    m, _ = load('scanner_ch5')
    return Profile(m, 'drive')


def circuit_profile_params():
    """AmdmCircuit parameters giving it the electrodes' truth profile: the broad term as C0/theta0,
    the narrow one as C1/theta1 (the circuit is part of the simulated hardware)."""
    p = truth_profile()
    terms = sorted(p.terms, key=lambda c: -c[2])  # broad first
    (c0, _, w0), (c1, _, w1) = terms
    return dict(profile=1, C0=c0, theta0=w0, C1=c1, theta1=w1, Cb=p.cb)


def truth_design():
    """J and the MJCF record, for printing beside the identification (never given to estimators
    except J, which the dissertation took from the design: 'J from geometry')."""
    m, _ = load('scanner_ch5')
    return dict(J=float(m.body_inertia[1][0]), k_mech=float(m.jnt_stiffness[0]), b=float(m.dof_damping[0]),
                k_identified_table=numeric(m, 'identified_k')[0])


# ---- plant climb, cached per process ------------------------------------------------------------
_CLIMBS = {}


def plant_params(v_carrier, seed):
    """The plant: scanner_ch5 from 1 mrad, the carrier, and the drive amplifier of section 5.4.1
    (`instruments.DRIVE_AMPLIFIER`: the electrodes, plant and circuit, get its output)."""
    return dict(model='scanner_ch5', theta_start=1e-3, V_carrier=v_carrier, seed=seed, **DRIVE_AMPLIFIER)


def climb(v_carrier=V_CARRIER, seed=1):
    """Runs the climb once per (carrier, seed, device) in this process; returns (serialised plant state,
    end time, drive phase at the end, (theta, omega) at the end, C_drive at the start (1 mrad))."""
    key = (float(v_carrier), int(seed), devices.key())
    if key in _CLIMBS:
        return _CLIMBS[key]
    sched = Schedule(CLIMB)
    t_end = CLIMB[-1][0]
    n = int(round(t_end / CLIMB_H))
    pl = Slave(fmu_path('MicroScannerPlant'), 'climb', **plant_params(v_carrier, seed))
    try:
        c_rest = pl.get('C_drive')[0]  # the electrodes at (nearly) rest: for the capacitance meter
        vin = [pl.vr['v_drive'], pl.vr['dv_drive']]
        ts = np.arange(n) * CLIMB_H
        v, dv = sched.drive_array(ts)
        f = pl.fmu
        for k in range(n):
            f.setReal(vin, [float(v[k]), float(dv[k])])
            f.doStep(currentCommunicationPoint=k * CLIMB_H, communicationStepSize=CLIMB_H)
        st = f.getFMUstate()
        blob = f.serializeFMUstate(st)
        f.freeFMUstate(st)
        x = tuple(pl.get('theta', 'omega'))
    finally:
        pl.close()
    _CLIMBS[key] = (blob, n * CLIMB_H, sched.end_phase(), x, c_rest)
    return _CLIMBS[key]


def climbed_plant(v_carrier=V_CARRIER, seed=1, name='plant'):
    """A plant instance in the state at the end of the climb (time t_climb); returns (Slave, t_climb,
    drive phase at t_climb)."""
    blob, t_end, phase = climb(v_carrier, seed)[:3]
    pl = Slave(fmu_path('MicroScannerPlant'), name, start_time=t_end, **plant_params(v_carrier, seed))
    st = pl.fmu.deSerializeFMUstate(blob)
    pl.fmu.setFMUstate(st)
    pl.fmu.freeFMUstate(st)
    pl.t0 = t_end
    return pl, t_end, phase


# ---- the coupled run -------------------------------------------------------------------------
#: the circuit's input extrapolation in our experiments: second order (AmdmCircuit's
#: input_order 2; the SPEC's first order lags the motion current by h in its rate factor,
#: which shifted the ring-down's capacitance by ~30 ns against the angle and biased the
#: reference delay identified from it: README, AmdmCircuit)
CIRCUIT_INPUT_ORDER = 2


def circuit_params(v_c0=V_CARRIER, seed=7, **kw):
    p = circuit_profile_params()
    p.update(V_c0=v_c0, f_c=F_CARRIER, seed=seed, input_order=CIRCUIT_INPUT_ORDER)
    p.update(kw)
    return p


class EstimatorRun:
    """One ScannerEstimator instance stepped sample by sample; collects its outputs and periods."""

    def __init__(self, params, n, start_time, name='est'):
        p = dict(params)
        p.setdefault('score_reference', True)
        self.s = Slave(fmu_path('ScannerEstimator'), name, start_time=start_time, **p)
        self.vin = [self.s.vr[k] for k in ('v_drive', 'y_cap', 'theta_ref')]
        self.vout = [self.s.vr[k] for k in EST_OUT]
        self.vint = [self.s.vr[k] for k in EST_INT]
        self.out = np.full((n, len(EST_OUT)), np.nan)
        self.cnt = np.zeros((n, len(EST_INT)), dtype=np.int64)
        self.t0 = start_time
        self.h = params.get('Ts', TS)

    def step(self, k, v, y, th_ref):
        f = self.s.fmu
        f.setReal(self.vin, [v, y, th_ref])
        f.doStep(currentCommunicationPoint=self.t0 + k * self.h, communicationStepSize=self.h)
        self.out[k] = f.getReal(self.vout)
        self.cnt[k] = f.getInteger(self.vint)

    def close(self):
        self.s.close()

    def result(self):
        r = {k: self.out[:, i] for i, k in enumerate(EST_OUT)}
        r.update({k: self.cnt[:, i] for i, k in enumerate(EST_INT)})
        r['periods'] = periods_of(r, 'period_count', 'period_t_peak', 'amplitude_deg', 'phase_deg')
        r['ref_periods'] = periods_of(r, 'ref_period_count', 'ref_period_t_peak', 'ref_amplitude_deg', 'ref_phase_deg')
        return r


def periods_of(r, count, t_peak, amp, phase):
    """Rows (t_peak, amplitude_deg, phase_deg) at the samples where the count went up (NaN phase
    where the FMU reported -1: no prior drive peak)."""
    c = np.asarray(r[count])
    idx = np.nonzero(np.diff(np.concatenate([[0], c])) > 0)[0]
    ph = np.asarray(r[phase])[idx].copy()
    ph[ph < 0] = np.nan
    return np.column_stack([np.asarray(r[t_peak])[idx], np.asarray(r[amp])[idx], ph])


def run_chain(duration, knots=None, v_carrier=V_CARRIER, plant_seed=1, circuit=None, estimators=(), est_start=0.0,
              hold_v=None):
    """The coupled run from the end of the climb for `duration` s at Ts = 1e-7 s.

    knots: drive frequency schedule relative to the start ((0, 31100), (duration, 31150) by
    default: the dissertation's steady-state sweep 31.10 -> 31.15 kHz); circuit: AmdmCircuit
    parameter overrides; estimators: a sequence of ScannerEstimator parameter dicts (or callables
    rec_so_far -> dict, called at est_start) stepped in the loop from est_start s after the start
    (outputs in the returned 'est' list, row 0 = the sample at est_start); hold_v: a DC drive
    [V] instead of the sweep (the ring-down). Returns dict(t, v, dv, y, theta, omega, v_o1, est,
    t0, knots, k_est)."""
    knots = knots or ((0.0, BAND[0]), (duration, BAND[1]))
    pl, t0, phase0 = climbed_plant(v_carrier, plant_seed)
    sched = Schedule(knots, t_offset=t0, phase0=phase0)
    n = int(round(duration / TS))
    cp = circuit_params(v_c0=v_carrier, **(circuit or {}))
    am = Slave(fmu_path('AmdmCircuit'), 'amdm', start_time=t0, **cp)
    k_est = int(round(est_start / TS))
    ests = []
    t = t0 + np.arange(n) * TS
    v, dv = sched.drive_array(t)
    if hold_v is not None:
        v, dv = np.full(n, float(hold_v)), np.zeros(n)
    y = np.empty(n)
    vo1 = np.empty(n)
    th = np.empty(n)
    om = np.empty(n)
    try:
        pf, af = pl.fmu, am.fmu
        p_in = [pl.vr['v_drive'], pl.vr['dv_drive']]
        p_out = [pl.vr['theta'], pl.vr['omega']]
        # a plant without our amplifier outputs (a brought FMU): its electrodes get the command
        p_amp = [pl.vr['v_amp'], pl.vr['dv_amp']] if 'dv_amp' in pl.vr else None
        a_in = [am.vr[k] for k in ('theta', 'omega', 'v_drive', 'dv_drive')]
        a_out = [am.vr['y_cap'], am.vr['v_o1']]
        x = pf.getReal(p_out)
        ya = af.getReal(a_out)
        for k in range(n):
            tk = float(t[k])
            vk, dvk = float(v[k]), float(dv[k])
            th[k], om[k] = x
            y[k], vo1[k] = ya
            if k == k_est and estimators:
                so_far = dict(t=t[:k + 1], v=v[:k + 1], y=y[:k + 1], theta=th[:k + 1])
                ests = [EstimatorRun(p(so_far) if callable(p) else p, n - k_est, tk, f'est{i}')
                        for i, p in enumerate(estimators)]
            for e in ests:
                e.step(k - k_est, vk, ya[0], x[0])
            # the circuit sees the electrodes' voltage and its rate at t_k as the previous step left
            # them (read before the new command reaches the amplifier)
            va, dva = pf.getReal(p_amp) if p_amp else (vk, dvk)
            af.setReal(a_in, [x[0], x[1], va, dva])
            af.doStep(currentCommunicationPoint=tk, communicationStepSize=TS)
            ya = af.getReal(a_out)
            pf.setReal(p_in, [vk, dvk])
            pf.doStep(currentCommunicationPoint=tk, communicationStepSize=TS)
            x = pf.getReal(p_out)
        results = [e.result() for e in ests]
    finally:
        for s in [pl, am] + [e for e in ests]:
            s.close()
    for r in results:
        r['idx'] = np.arange(k_est, n)
    return dict(t=t, v=v, dv=dv, y=y, theta=th, omega=om, v_o1=vo1, est=results, t0=t0, knots=knots,
                v_carrier=v_carrier, k_est=k_est)


def failed_score(message):
    """The score of a run the FMU refused (a diverged filter): NaN metrics and the reason."""
    nan = float('nan')
    return dict(theta_rmse_rad=nan, theta_rmse_deg=nan, theta_delayed_rmse_rad=nan, amplitude_rmse_deg=nan,
                amplitude_bias_deg=nan, phase_rmse_deg=nan, phase_bias_deg=nan, n_periods=0, n_paired=0, n_phase=0,
                failed=message)


def replay(rec, params, i0=0, i1=None, decimate=1, y=None, theta_ref=None):
    """A ScannerEstimator (params) run on rows i0:i1 of a record, every `decimate`-th sample
    (Ts = decimate*1e-7: a slower DAQ sampling the same analog signals); y overrides the record's
    measurement (e.g. the bypass readout). Returns the estimator's outputs (EstimatorRun.result)
    with 'idx' (the record rows used)."""
    i1 = len(rec['t']) if i1 is None else i1
    idx = np.arange(i0, i1, decimate)
    yy = rec['y'] if y is None else y
    tr = rec['theta'] if theta_ref is None else theta_ref
    p = dict(params)
    p['Ts'] = decimate * TS
    e = EstimatorRun(p, len(idx), float(rec['t'][i0]), 'replay')
    try:
        for j, k in enumerate(idx):
            e.step(j, float(rec['v'][k]), float(yy[k]), float(tr[k]))
        r = e.result()
    finally:
        e.close()
    r['idx'] = idx
    return r


# ---- scoring ---------------------------------------------------------------------------------
def pair_periods(est, ref, max_dt):
    """Pairs each estimated period with the reference period of nearest t_peak within max_dt
    (the pairing of fmu_estimator::estimation::period_metrics::score_periods)."""
    pairs = []
    if len(ref) == 0:
        return np.empty((0, 2, 3))
    for row in est:
        j = int(np.argmin(np.abs(ref[:, 0] - row[0])))
        if abs(ref[j, 0] - row[0]) <= max_dt:
            pairs.append((row, ref[j]))
    return np.array(pairs).reshape(-1, 2, 3)


def score(rec, r, t_from, t_to=None, sign=1.0):
    """Table 5.3's metrics of an estimator run r on record rec over [t_from, t_to] (absolute
    times): theta RMSE of the FMU's present output theta (describes t_{k+1}) against the truth
    theta(t_{k+1}), and of the delayed posterior; amplitude and phase RMSE over the motion periods
    whose angle peak falls in the window, paired with the truth's periods (the same FMU code run on
    sign*theta_true: sign = -1 aligns an estimate that converged to -theta, SPEC 6.6)."""
    t_to = rec['t'][-1] if t_to is None else t_to
    idx = r['idx'] if 'idx' in r else np.arange(len(rec['t']))
    t_next = rec['t'][idx] + (idx[1] - idx[0] if len(idx) > 1 else 1) * TS
    th_next = np.interp(t_next, rec['t'], rec['theta'])
    ok = (t_next >= t_from) & (t_next <= t_to)
    e = r['theta'][ok] - sign * th_next[ok]
    th_rmse = float(np.sqrt(np.mean(e ** 2)))
    td = r['t_delayed']
    okd = ok & np.isfinite(td) & (td >= t_from)
    ed = r['theta_delayed'][okd] - sign * np.interp(td[okd], rec['t'], rec['theta'])
    thd_rmse = float(np.sqrt(np.mean(ed ** 2))) if okd.any() else float('nan')
    ref = r['ref_periods'] if sign > 0 else None
    if ref is None:
        raise ValueError('sign -1: score with score_sign_flipped (needs the truth periods of -theta)')
    return _score_periods(r['periods'], ref, t_from, t_to, th_rmse, thd_rmse)


def _score_periods(est, ref, t_from, t_to, th_rmse, thd_rmse):
    f_m = band()[0] / 2
    est = est[(est[:, 0] >= t_from) & (est[:, 0] <= t_to)]
    pairs = pair_periods(est, ref, 0.25 / f_m)
    da = pairs[:, 0, 1] - pairs[:, 1, 1]
    dp = pairs[:, 0, 2] - pairs[:, 1, 2]
    okp = np.isfinite(dp)
    dp = (dp[okp] + 90.0) % 180.0 - 90.0
    return dict(theta_rmse_rad=th_rmse, theta_rmse_deg=math.degrees(th_rmse), theta_delayed_rmse_rad=thd_rmse,
                amplitude_rmse_deg=float(np.sqrt(np.mean(da ** 2))) if len(da) else float('nan'),
                amplitude_bias_deg=float(np.mean(da)) if len(da) else float('nan'),
                phase_rmse_deg=float(np.sqrt(np.mean(dp ** 2))) if len(dp) else float('nan'),
                phase_bias_deg=float(np.mean(dp)) if len(dp) else float('nan'),
                n_periods=int(len(est)), n_paired=int(len(pairs)), n_phase=int(len(dp)))


def score_sign_flipped(rec, r, r_neg_truth, t_from, t_to=None):
    """Scores a run r that converged to -theta: theta errors against -theta_true, periods against
    the truth periods computed by the FMU on -theta_true (r_neg_truth: a run whose theta_ref was
    -theta, e.g. the same replay with theta_ref = -rec['theta'])."""
    t_to = rec['t'][-1] if t_to is None else t_to
    idx = r['idx'] if 'idx' in r else np.arange(len(rec['t']))
    t_next = rec['t'][idx] + TS
    th_next = np.interp(t_next, rec['t'], rec['theta'])
    ok = (t_next >= t_from) & (t_next <= t_to)
    th_rmse = float(np.sqrt(np.mean((r['theta'][ok] + th_next[ok]) ** 2)))
    td = r['t_delayed']
    okd = ok & (td >= t_from)
    thd = float(np.sqrt(np.mean((r['theta_delayed'][okd] + np.interp(td[okd], rec['t'], rec['theta'])) ** 2)))
    return _score_periods(r['periods'], r_neg_truth['ref_periods'], t_from, t_to, th_rmse, thd)
