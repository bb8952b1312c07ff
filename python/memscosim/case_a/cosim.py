"""Case A coupled co-simulation master (SPEC §2) through fmpy:

    drive u(t) -> PiezoStagePlant (u_tilt_y, temperature)
               -> ParallelPlateSensor (theta_y/omega_y = main axis Y, theta_x/omega_x = off axis,
                                        u_drive, du_drive, bias_on, temperature)
               -> StageEstimator (u_drive, y_1A..y_2B)

Communication step = the estimator's Ts (1.6e-6 s); the plant sub-steps internally (1.6e-7 s).

Timing convention at communication point t_k = k*Ts (all three FMUs see the same u_k, held
over [t_k, t_k+1) - the estimator's zero-order-hold model):
  1. u_k, du_k evaluated at t_k;
  2. the plant's outputs describe x(t_k) (its state after the previous step);
  3. the sensor is set with x(t_k) and the drive voltage on the electrodes and its rate, and read:
     y(t_k) (algebraic; noise is drawn per step). The drive is u_k, du_k, unless the plant's PZT
     drive amplifier has a bandwidth (PiezoStagePlant's amp_bandwidth > 0, e.g.
     instruments.PZT_AMPLIFIER): then the sensor's feedthrough sees the electrodes, the plant's
     v_amp, dv_amp at t_k as the previous step left them (read before the new command is set, like
     case B's master), its rate averaged over the sample period;
  4. the estimator is given the drive voltage at t_k (v_amp: the amplified driving voltage the
     dissertation's scope recorded beside the sensing signals, section 3.6.1; the command u_k
     behind an ideal amplifier) and y(t_k), and stepped; its outputs then describe t_{k+1}
     (the a-priori estimate, SPEC §3.4 / stage_estimator.rs);
  5. the plant is given u_k and stepped: its outputs describe x(t_{k+1}).
Row k of the returned arrays therefore holds quantities at t_{k+1} for the truth, estimate and
gyro, and at t_k for u, y and the sensor's drive (the inputs of step k).
"""
import math

import numpy as np

from .. import fmu_path
from ..identification import require
from ..instruments import PZT_AMPLIFIER
from ..progress import Progress
from ..slave import Slave

#: records of at least this many steps show a progress bar on stderr (rate, ETA)
PROGRESS_MIN_STEPS = 200_000

TS = 1.6e-6
#: the plant parameters every run starts from, before its `plant=`: the stage's PZT drive amplifier
#: (instruments.PZT_AMPLIFIER: 25 kHz, 5 uV/sqrt(Hz)), which the dissertation's stage had and the
#: estimator does not model; `plant=dict(amp_bandwidth=0, amp_noise=0)` gives the ideal drive
PLANT_DEFAULTS = dict(PZT_AMPLIFIER)
#: `plant=IDEAL_DRIVE`: the stage driven by the command itself (no amplifier lag, no amplifier
#: noise) - the world the estimator's model describes, for tests of the estimator where it holds
IDEAL_DRIVE = dict(amp_bandwidth=0.0, amp_noise=0.0)
CH = ['1A', '1B', '2A', '2B']
EST_OUT = ['theta', 'omega', 'P_theta', 'P_omega', 'nis']
PLANT_OUT = ['theta_x', 'theta_y', 'omega_x', 'omega_y', 'gyro_x', 'gyro_y', 'gyro_z']

#: the StageEstimator parameters an identification provides (case_a.ident.identify): the estimator
#: gets them from there and from nowhere else. The FMU's start values are the dissertation's
#: Table 3.3, which is also this plant's truth, so a key left out would be filled from the truth:
#: `run` and `ident.run_estimator_offline` refuse parameters without every one of them.
ESTIMATOR_KEYS = ['omega_n', 'zeta', 'b_c', 'Q', 'R'] + [f'{p}_{c}' for c in CH for p in ('D_n', 'eta')]
#: design values: the electrode geometry of the sensing circuit (Table A.2; the sensor FMU's and
#: the estimator FMU's start values). No experiment of case A identifies it (the gap D_n and the
#: gain eta of each channel absorb what the geometry does to the signal), so the estimator is
#: given it explicitly, as a named design value rather than an FMU default
ELECTRODES_DESIGN = dict(W=2.78e-3, S_A=0.4e-3, S_B=0.32e-3, D_W=0.195e-3, eps_r=1.0)
#: the dissertation's identified values (Table 3.3) and the sensor's nominal gain / gap - which
#: are this plant's true values. A fixed parameter set for tests that must not depend on an
#: identification having run (they pass it explicitly); never a default of `run`
NOMINAL_ESTIMATOR = dict(omega_n=2 * math.pi * 1714.5, zeta=0.005, b_c=3782.5,
                         **{f'D_n_{c}': 19.2e-6 for c in CH}, **{f'eta_{c}': -2.40752e7 for c in CH})


def estimator_fmu_parameters(estimator, ts, source='the estimator parameters'):
    """The StageEstimator's FMU parameters: the design values (ELECTRODES_DESIGN), then
    `estimator`, which must hold every ESTIMATOR_KEYS (MissingIdentification names the missing
    ones and `source`), and the sample period ts."""
    require(estimator or {}, ESTIMATOR_KEYS, source)
    p = dict(ELECTRODES_DESIGN)
    p.update(estimator)
    p['Ts'] = ts
    return p


def electrode_vrs(pl):
    """The value references of the plant's electrode voltage and rate (v_amp, dv_amp) for the
    sensor's drive feedthrough, or None: the sensor then gets the drive itself (u_k, du_k). None
    when the plant declares no such outputs (a brought plant), and when its amplifier is ideal
    (amp_bandwidth = 0, PiezoStagePlant's default): its legs then get the command held over the
    step, whose rate within the step (dv_amp) is 0, where the chain's sensor has always seen the
    drive's own du/dt - case A as it was. A plant with dv_amp and no amp_bandwidth has its own
    amplifier: its outputs are used."""
    if 'dv_amp' not in pl.vr or 'v_amp' not in pl.vr:
        return None
    if 'amp_bandwidth' in pl.vr and pl.fmu.getReal([pl.vr['amp_bandwidth']])[0] == 0.0:
        return None
    return [pl.vr['v_amp'], pl.vr['dv_amp']]


def sine_drive(amp, freq, phase=0.0, offset=0.0):
    """u(t) = offset + amp sin(2 pi f t + phase) and its derivative."""
    w = 2 * math.pi * freq

    def u(t):
        return offset + amp * math.sin(w * t + phase), amp * w * math.cos(w * t + phase)
    return u


def run(duration, drive, temperature=22.9, bias_on=True, estimator=None, plant=None, sensor=None,
        ts=TS, with_estimator=True, bias_schedule=None):
    """Runs the coupled chain for `duration` seconds at communication step `ts`.

    drive: callable t -> (u, du/dt) [V, V/s], or an array of u_k (du then by central difference).
    estimator / plant / sensor: FMU parameter dicts (plant=instruments.PZT_AMPLIFIER: the stage's
    drive amplifier, whose output the sensor's feedthrough then sees). The estimator's must hold every
    ESTIMATOR_KEYS (an identification's values, `ident.load_params`; MissingIdentification
    otherwise - nothing is filled in from the plant or the FMU's start values), it may add
    options (jacobian, use_*, the initial state); with_estimator=False needs none.
    bias_schedule: optional callable k -> bool overriding bias_on per step.
    Returns dict of numpy arrays: t (t_{k+1}), u, du, y (N x 4, at t_k), truth_theta, truth_omega
    (plant main axis Y at t_{k+1}), off_theta, off_omega (X axis), theta, omega, P_theta, P_omega,
    nis (estimate at t_{k+1}), gyro (N x 3), u_drive, du_drive (what the sensor was given as the
    drive at t_k: u and du, or the plant's v_amp and dv_amp, see `electrode_vrs`).
    """
    n = int(round(duration / ts))
    if callable(drive):
        ud = np.array([drive(k * ts) for k in range(n)])
        u_arr, du_arr = ud[:, 0], ud[:, 1]
    else:
        u_arr = np.asarray(drive, float)[:n]
        du_arr = np.gradient(u_arr, ts)
    est_p = estimator_fmu_parameters(estimator, ts, 'case_a.cosim.run(estimator=...)') if with_estimator else None
    sen_p = dict(sensor or {})
    pl_p = dict(PLANT_DEFAULTS, **(plant or {}))

    y = np.empty((n, 4))
    drv = np.empty((n, 2))
    po = np.empty((n, len(PLANT_OUT)))
    eo = np.full((n, len(EST_OUT)), np.nan)
    pl = Slave(fmu_path('PiezoStagePlant'), 'plant', **pl_p)
    se = Slave(fmu_path('ParallelPlateSensor'), 'sensor', **sen_p)
    es = Slave(fmu_path('StageEstimator'), 'estimator', **est_p) if with_estimator else None
    try:
        pf, sf = pl.fmu, se.fmu
        pl.set(temperature=temperature)
        se.set(temperature=temperature, bias_on=bias_on)
        vr_pl_in = [pl.vr['u_tilt_y']]
        vr_pl_out = [pl.vr[k] for k in PLANT_OUT]
        vr_se_in = [se.vr[k] for k in ('theta_x', 'theta_y', 'omega_x', 'omega_y', 'u_drive', 'du_drive')]
        vr_se_out = [se.vr['y_' + c] for c in CH]
        vr_bias = [se.vr['bias_on']]
        vr_amp = electrode_vrs(pl)
        if es is not None:
            ef = es.fmu
            vr_es_in = [es.vr[k] for k in ['u_drive'] + ['y_' + c for c in CH]]
            vr_es_out = [es.vr[k] for k in EST_OUT]
        x = pf.getReal(vr_pl_out)  # x(t_0)
        bias_state = bool(bias_on)
        bar = Progress(n, 'case A chain', unit='step') if n >= PROGRESS_MIN_STEPS else None
        va_prev = 0.0
        for k in range(n):
            if bar is not None and k % 25000 == 0 and k:
                bar.update(25000)
            t = k * ts
            uk, duk = float(u_arr[k]), float(du_arr[k])
            if bias_schedule is not None:
                b = bool(bias_schedule(k))
                if b != bias_state:
                    sf.setBoolean(vr_bias, [b])
                    bias_state = b
            # the electrodes at t_k as the previous step left them (before the new command is set);
            # their rate averaged over the sample period that ends at t_k: the readout's
            # anti-aliasing does not pass the current spike of each DAC step through the
            # feedthrough (the instantaneous rate at t_k is the low point of a sawtooth: 0.88 of
            # the drive's du/dt at 1700 Hz and 25 kHz)
            if vr_amp:
                va, dva = pf.getReal(vr_amp)
                if k:
                    dva = (va - va_prev) / ts
                va_prev = va
            else:
                va, dva = uk, duk
            drv[k] = va, dva
            sf.setReal(vr_se_in, [x[0], x[1], x[2], x[3], va, dva])
            yk = sf.getReal(vr_se_out)
            y[k] = yk
            sf.doStep(currentCommunicationPoint=t, communicationStepSize=ts)
            if es is not None:
                ef.setReal(vr_es_in, [va, *yk])
                ef.doStep(currentCommunicationPoint=t, communicationStepSize=ts)
                eo[k] = ef.getReal(vr_es_out)
            pf.setReal(vr_pl_in, [uk])
            pf.doStep(currentCommunicationPoint=t, communicationStepSize=ts)
            x = pf.getReal(vr_pl_out)
            po[k] = x
        if bar is not None:
            bar.update(n - bar.done)
    finally:
        for s in (pl, se, es):
            if s is not None:
                s.close()
    return dict(t=(np.arange(n) + 1) * ts, u=u_arr, du=du_arr, y=y,
                truth_theta=po[:, 1], truth_omega=po[:, 3], off_theta=po[:, 0], off_omega=po[:, 2],
                gyro=po[:, 4:7], theta=eo[:, 0], omega=eo[:, 1], P_theta=eo[:, 2], P_omega=eo[:, 3],
                nis=eo[:, 4], u_drive=drv[:, 0], du_drive=drv[:, 1])
