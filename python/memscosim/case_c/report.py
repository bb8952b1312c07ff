"""Case C end to end for the report (SPEC §6; dissertation ch. 5): identification from simulated
experiments, the steady-state co-simulation MicroScannerPlant -> AmdmCircuit -> ScannerEstimator
(EKF and UKF in the loop) through fmpy, Table 5.3 beside the dissertation and the 0.18 deg target,
the sign ambiguity, the AMDM bypass, and the sensitivity to the sampling rate and the carrier.

    section(out_dir, quick) -> (markdown_lines, params_dict)
    study_point(kind, value, seed, quick=False) -> dict      (pure: one point of a study)

usage: python -m memscosim.case_c.report [--quick] [--out DIR]

Records (simulated time; MuJoCo at 1e-8 s): the climb 65 ms (once per carrier and plant seed),
the ring-down 8 ms, the zero-motion record 1 ms, the training and test sweeps (full: 20 ms each =
the band 31.10 -> 31.15 kHz at 2.5 Hz/ms; quick: the first 2.3 / 3.3 ms of it). Scores exclude the
first 0.5 ms after the estimators start (convergence) and the AMDM filters' first 0.3 ms.
"""
import argparse
import json
import math
import os
import time

import numpy as np

from .. import RESULTS, claims, devices
from ..identification import read as read_identification, require
from . import cosim as C
from . import ident as I
from ..output import jsonable, pyplot, save_figure, write_rows

SIZES = {False: dict(train=20.3e-3, test=20.3e-3), True: dict(train=2.3e-3, test=3.3e-3)}
SETTLE = 0.3e-3        # AMDM filters' start-up, not used
CONVERGE = 0.5e-3      # estimators' convergence, not scored
TABLE_5_3 = dict(EKF=dict(amplitude=5.04, phase=1.82), UKF=dict(amplitude=0.63, phase=0.39))
TARGET_PHASE_DEG = 0.18
FILTERS = ((1, 'EKF'), (2, 'UKF'))
P_INIT = I.P_INIT

_CACHE = {}


def seeds(seed):
    """Every seed of one experiment set, derived from one integer."""
    return dict(plant_train=10 * seed + 1, plant_test=10 * seed + 2, plant_ringdown=10 * seed + 3,
                circuit_train=100 * seed + 11, circuit_test=100 * seed + 12, ringdown=100 * seed + 31,
                noise=100 * seed + 21)


def experiments(seed=1, quick=False, v_carrier=C.V_CARRIER):
    """The identification experiments and the training sweep (cached per process)."""
    key = ('exp', seed, quick, v_carrier, devices.key())
    if key not in _CACHE:
        s = seeds(seed)
        rd = _CACHE.setdefault(('rd', seed, devices.key()), None) or I.ringdown_experiment(plant_seed=s['plant_ringdown'], seed=s['ringdown'])
        _CACHE[('rd', seed, devices.key())] = rd
        ny = I.noise_record(seed=s['noise'], v_c0=v_carrier)
        train = I.steady_experiment(SIZES[quick]['train'], s['plant_train'], s['circuit_train'], v_carrier=v_carrier)
        _CACHE[key] = (rd, ny, train)
    return _CACHE[key]


def identification(seed=1, quick=False, v_carrier=C.V_CARRIER):
    key = ('ident', seed, quick, v_carrier, devices.key())
    if key not in _CACHE:
        rd, ny, train = experiments(seed, quick, v_carrier)
        rk = ('rdident', seed, devices.key())
        if rk not in _CACHE:
            _CACHE[rk] = I.identify_ringdown(rd)
        _CACHE[key] = I.identify(train, rd, ny, ringdown=_CACHE[rk], settle=SETTLE)
    return _CACHE[key]


def coupled_test(seed=1, quick=False, v_carrier=C.V_CARRIER):
    """The test sweep with the EKF and the UKF in the loop (MicroScannerPlant -> AmdmCircuit ->
    ScannerEstimator x 2 through fmpy), both started at SETTLE from the corrected reference."""
    key = ('test', seed, quick, v_carrier, devices.key())
    if key not in _CACHE:
        ident = identification(seed, quick, v_carrier)
        s = seeds(seed)

        def init(kind):
            def make(so_far):
                rec = dict(theta_psd=I.psd(so_far['theta'], s['circuit_test'] + 1))
                th0, om0 = I.initial_state(rec, len(so_far['theta']) - 1, ident['psd_delay'], ident['psd_bias'])
                return I.estimator_params(ident, kind, theta_init=th0, omega_init=om0, **P_INIT)
            return make
        rec = I.steady_experiment(SIZES[quick]['test'], s['plant_test'], s['circuit_test'],
                                  estimators=[init(k) for k, _ in FILTERS], est_start=SETTLE, v_carrier=v_carrier)
        _CACHE[key] = rec
    return _CACHE[key]


def t_score(rec):
    return rec['t'][0] + SETTLE + CONVERGE


def table(rec):
    """Table 5.3's metrics of the in-loop estimators, by name."""
    return {name: C.score(rec, r, t_score(rec)) for (_, name), r in zip(FILTERS, rec['est'])}


def linearity(rec, ident):
    """How nonlinear the measurement is over the filters' uncertainty on the test (UKF run, scored
    window): sigma_theta (rms of sqrt(P_theta)), its ratio to theta0, and the second-order term
    (1/2)|h''|max P_theta of h = a_cir C0 exp(-(theta/theta0)^2) + .. (|h''| is largest at 0:
    2|a_cir| C0/theta0^2) against sqrt(R)."""
    r = rec['est'][1]
    ok = rec['t'][r['idx']] >= t_score(rec)
    p = np.asarray(r['P_theta'])[ok]
    sig = float(np.sqrt(np.mean(p)))
    h2 = 2.0 * abs(ident['a_cir']) * ident['C0'] / ident['theta0'] ** 2
    term = 0.5 * h2 * sig ** 2
    return dict(sigma_theta=sig, sigma_over_theta0=sig / ident['theta0'], curvature_term_V=term,
                curvature_over_sqrtR=term / math.sqrt(ident['R']))


def test_init(rec, ident, sign=1.0, k=None):
    k = rec['k_est'] if k is None else k
    th0, om0 = I.initial_state(rec, k, ident['psd_delay'], ident['psd_bias'], sign=sign)
    return dict(theta_init=th0, omega_init=om0, **P_INIT)


# ---- the AMDM bypass -------------------------------------------------------------------------
def dc_readout(rec, seed, sigma=0.013856):
    """The same electrodes read by a DC transimpedance amplifier instead of the AMDM chain
    (CombSensor-style, computed here from the plant's theta, omega and the drive):
    y = R_f * d[V (C_s(theta) + C_p)]/dt = R_f * (V C_s'(theta) omega + dV/dt (C_s(theta) + C_p)) + noise,
    C_s the electrodes' truth profile (MJCF), C_p the AmdmCircuit's 2 pF, R_f 17.86 kOhm, the
    noise of the AMDM output (same sigma). Returns (y, motion part, feedthrough part)."""
    p = C.truth_profile()
    cs = np.array([p.c(x) for x in rec['theta']])
    dcs = np.array([p.dc(x) for x in rec['theta']])
    c_p = 2e-12
    motion = I.R_F * rec['v'] * dcs * rec['omega']
    feed = I.R_F * rec['dv'] * (cs + c_p)
    rng = np.random.default_rng(seed)
    return motion + feed + rng.normal(0.0, sigma, len(cs)), motion, feed


# ---- study points ----------------------------------------------------------------------------
def study_point(kind, value, seed=1, quick=False):
    """One point of a study, a pure function of its arguments (the plant runs it needs are cached
    per process, which does not change the result). kinds:
    - 'sampling': value = DAQ rate [Hz] (1e6, 2e6, 5e6, 10e6): the same analog records sampled
      every 1e7/value-th row; Q_theta and the delay re-identified on the decimated training sweep;
    - 'carrier': value = carrier amplitude [V]: plant (mean-square torque), circuit, whole
      identification and test at that carrier;
    - 'sign': value = +1 or -1: the estimators started from +/- the reference state;
    - 'bypass': value = 0 (AMDM) or 1 (DC transimpedance readout, identified the same way);
    - 'prior': value = scale of the start state (1: the reference's; 0.5, 0.25, 0.1: that fraction
      of it, with a prior that covers the error): metrics over the convergence window (the first
      CONVERGE s, excluded elsewhere) and after it — where the sigma points spread over the
      Gaussian's width.
    Returns dict(kind, value, seed, EKF={metrics}, UKF={metrics}, ...)."""
    out = dict(kind=kind, value=value, seed=seed, quick=quick)
    if kind == 'carrier':
        ident = identification(seed, quick, float(value))
        rec = coupled_test(seed, quick, float(value))
        out.update(table(rec))
        out['ident'] = {k: ident[k] for k in ('a_cir', 'b_cir', 'delay', 'R', 'R_noise', 'Q_theta')}
        return out
    ident = identification(seed, quick)
    rec = coupled_test(seed, quick)
    rd, ny, train = experiments(seed, quick)
    k0 = rec['k_est']
    if kind == 'sampling':
        # explicit Euler (Eq. 82, the estimator's default) and semi-implicit Euler: the explicit
        # step's spurious growth det G - 1 = Ts^2 k/J grows with Ts (4.4e-5 at 10 MHz, 9.4e-3 at 1 MHz)
        # the semi-implicit variant identifies its Q_theta at the explicit variant's calibrated
        # delay (not the lumped fit's), then calibrates its own
        dec = int(round(1.0 / (float(value) * C.TS)))
        out['Ts'] = dec * C.TS
        for euler, suffix in ((1, ''), (2, '_semi')):
            if dec == 1 and euler == 1:
                idn = ident
            else:
                idn = I.identify(train, rd, ny, ringdown=ident, settle=SETTLE, decimate=dec, euler=euler,
                                 delay_start=None if euler == 1 else idn['delay'])
            out['ident' + suffix] = {k: idn.get(k, '') for k in ('Q_theta', 'delay', 'Q_at_bound', 'delay_cal_follow')}
            for fk, name in FILTERS:
                try:
                    r = C.replay(rec, I.estimator_params(idn, fk, **test_init(rec, idn)), k0, decimate=dec)
                    out[name + suffix] = C.score(rec, r, t_score(rec))
                except C.FMICallException as e:
                    out[name + suffix] = C.failed_score(f'the FMU refused a step (diverged): {e}')
        return out
    if kind == 'sign':
        sg = float(value)
        for fk, name in FILTERS:
            tr = sg * rec['theta']
            r = C.replay(rec, I.estimator_params(ident, fk, **test_init(rec, ident, sign=sg)), k0, theta_ref=tr)
            # aligned: the truth fed to the same period code is sign*theta (r['ref_periods'])
            out[name] = C.score_sign_flipped(rec, r, r, t_score(rec)) if sg < 0 else C.score(rec, r, t_score(rec))
            # unaligned: the same run scored against +theta_true
            rr = C.replay(rec, I.estimator_params(ident, fk, **test_init(rec, ident, sign=sg)), k0)
            out[name + '_unaligned'] = C.score(rec, rr, t_score(rec))
        return out
    if kind == 'bypass':
        if not value:
            out.update(table(rec))
            return out
        s = seeds(seed)
        y_tr, m_tr, f_tr = dc_readout(train, s['circuit_train'] + 500)
        y_te, m_te, f_te = dc_readout(rec, s['circuit_test'] + 500)
        idn = I.identify(dict(train, y=y_tr), rd, ny, ringdown=ident, settle=SETTLE, y=y_tr)
        out['ident'] = {k: idn[k] for k in ('a_cir', 'b_cir', 'delay', 'R', 'Q_theta', 'lumped_fit_rms')}
        k1 = int(round(SETTLE / C.TS))
        out['feedthrough_rms_V'] = float(np.std(f_te[k1:]))
        out['motion_rms_V'] = float(np.std(m_te[k1:]))
        for fk, name in FILTERS:
            r = C.replay(rec, I.estimator_params(idn, fk, **test_init(rec, idn)), k0, y=y_te)
            out[name] = C.score(rec, r, t_score(rec))
        return out
    if kind == 'prior':
        sc = float(value)
        t0 = rec['t'][k0]
        for fk, name in FILTERS:
            p = test_init(rec, ident)
            err = (1.0 - sc) * abs(p['theta_init']) + 5 * I.PSD.noise
            p.update(theta_init=sc * p['theta_init'], omega_init=sc * p['omega_init'], P_theta_init=err ** 2,
                     P_omega_init=(err * 2 * math.pi * C.band()[0] / 2) ** 2)
            r = C.replay(rec, I.estimator_params(ident, fk, **p), k0)
            out[name] = C.score(rec, r, t0, t0 + CONVERGE)
            out[name + '_after'] = C.score(rec, r, t_score(rec))
        return out
    raise ValueError(f'unknown study kind {kind!r}')


# ---- the section's conclusions, written from their numbers (memscosim.claims) ----------------
#: sigma_theta / theta0 at and above which the filters' uncertainty counts as comparable to the
#: Gaussian's width, and the second-order term / sqrt(R) at and above which it counts as not small
COMPARABLE = 0.1
#: the lumped model's residual counts as a mismatch beyond the circuit noise above this ratio
MISMATCH_RATIO = 1.1


def _pct(d):
    return f'{100 * d:+.1f} %'


def filter_verdict(e, u):
    """The Table 5.3 verdict, UKF (u) against EKF (e) (score dicts): each of amplitude and phase
    RMSE is a tie when the UKF's differs from the EKF's by at most the standard error of an RMSE
    over the periods scored (claims.rmse_se). Returns (markdown sentence, verdict) with verdict
    'tie', 'ukf' (the UKF lower in one metric at least, higher in none), 'ekf' or 'mixed'."""
    parts, orders, tols = [], {}, []
    for metric, key, n in (('amplitude', 'amplitude_rmse_deg', min(e['n_paired'], u['n_paired'])),
                           ('phase', 'phase_rmse_deg', min(e['n_phase'], u['n_phase']))):
        tol = claims.rmse_se(n)
        orders[metric] = claims.order(u[key], e[key], tol)
        parts.append(f'{metric} RMSE {_pct(claims.relative_difference(u[key], e[key]))}')
        tols.append(f'{100 * tol:.1f} % ({n} periods)')
    tols = tols[:1] if tols[0] == tols[1] else tols
    diff = (f'UKF against EKF: {", ".join(parts)}; a tie is a difference within the standard error of an RMSE over '
            f'the n periods scored, 1/√(2n) = {" and ".join(tols)}')
    lower = [m for m, o in orders.items() if o == claims.LOWER]
    higher = [m for m, o in orders.items() if o == claims.HIGHER]
    if lower and higher:
        return (f'**Neither filter beats the other here**: the UKF is lower in {claims.join(lower)} RMSE and higher in '
                f'{claims.join(higher)} ({diff}).'), 'mixed'
    if lower:
        return f'**The UKF beats the EKF here** in {claims.join(lower)} RMSE ({diff}).', 'ukf'
    if higher:
        return f'**The EKF beats the UKF here** in {claims.join(higher)} RMSE ({diff}).', 'ekf'
    return f'**The UKF does not beat the EKF here**: the two tie ({diff}).', 'tie'


def linearity_explanation(verdict, lin, sqrt_r, lumped_rms, noise_rms, table=None):
    """Why the filters tie or differ: the size of the unscented transform's second-order term
    against the measurement noise (small below COMPARABLE of sqrt(R)), the lumped model's residual
    against the circuit noise (a mismatch above MISMATCH_RATIO), sigma_theta against theta0
    (comparable at and above COMPARABLE), and whether that explains `verdict` (filter_verdict)."""
    table = table or TABLE_5_3
    small = lin['curvature_over_sqrtR'] < COMPARABLE
    L = [f'The filters\' angle uncertainty is sigma_theta = {lin["sigma_theta"]:.2e} rad (rms of sqrt(P_theta) over the '
         f'scored window), {lin["sigma_over_theta0"]:.1e} of the identified theta0; the second-order term the unscented '
         f'transform adds to the predicted measurement, (1/2)|h\'\'|P_theta <= {lin["curvature_term_V"]:.2e} V, is '
         f'{lin["curvature_over_sqrtR"]:.1e} of the measurement noise sqrt(R) = {sqrt_r:.3f} V']
    if small:
        L.append(f'below {COMPARABLE:g} of it: the sigma points sit where the Gaussian is locally linear, so the unscented '
                 'and the first-order linearisations give the same gain')
    else:
        L.append(f'not below {COMPARABLE:g} of it: the sigma points see the Gaussian\'s curvature, where the unscented '
                 'and the first-order linearisations part')
    ratio = lumped_rms / noise_rms
    if ratio > MISMATCH_RATIO:
        L.append(f'the errors are model mismatch (the lumped model\'s residual is {ratio:.1f}x the circuit noise) and noise, '
                 'common to both')
    else:
        L.append(f'the lumped model\'s residual is {ratio:.2f}x the circuit noise: the errors are noise, common to both')
    text = L[0] + ', ' + L[1] + '; ' + L[2] + '.'
    if verdict == 'tie' and not small:
        text += ' That term does not explain the tie.'
    elif verdict in ('ukf', 'ekf', 'mixed') and small:
        text += ' That term does not explain the difference: the filters differ although the measurement is locally linear.'
    x = table['EKF']['amplitude'] / table['UKF']['amplitude']
    if lin['sigma_over_theta0'] < COMPARABLE:
        text += (f' The dissertation\'s EKF lost {x:.0f}x in amplitude to its linearisation; that needs sigma_theta '
                 f'comparable to theta0 (during acquisition: see the prior study), which an identified model at 10 MHz '
                 f'does not leave here (sigma_theta/theta0 below {COMPARABLE:g}).')
    else:
        text += (f' The dissertation\'s EKF lost {x:.0f}x in amplitude to its linearisation, which needs sigma_theta '
                 f'comparable to theta0: here sigma_theta/theta0 is at least {COMPARABLE:g}.')
    return text


def mismatch_clause(lumped_rms, noise_rms):
    """The lumped model's residual against the circuit noise: a mismatch above MISMATCH_RATIO."""
    ratio = lumped_rms / noise_rms
    if ratio > MISMATCH_RATIO:
        return f'{ratio:.1f}x the noise: the mismatch the filters live with'
    return f'{ratio:.2f}x the noise, within {100 * (MISMATCH_RATIO - 1):.0f} % of it: no mismatch beyond the noise'


def phase_bias_sentence(sr, st, test_bias, psd_err, t_m):
    """Where the phase bias comes from. sr / st: the EKF's period scores on the training sweep
    against the corrected reference / the truth. The calibrated delay 'zeroes' the mean phase
    against the reference when |bias| <= its standard error (per-period rms / sqrt(n)); the
    reference lags (psd_err > 0) or leads the truth by its delay error; the bias against the
    truth is inherited from that error and the calibration's noise when it is within the error
    plus two standard errors."""
    se = sr['phase_rmse_deg'] / math.sqrt(max(sr['n_phase'], 1))
    zeroes = abs(sr['phase_bias_deg']) <= se
    err_deg = 360 * psd_err / t_m
    out = [('Phase bias: on the training sweep the calibrated delay zeroes the EKF\'s mean phase against the corrected '
            'reference (' if zeroes else
            'Phase bias: on the training sweep the calibrated delay leaves the EKF\'s mean phase against the corrected '
            'reference off by more than its standard error (')
           + f'{sr["phase_bias_deg"]:+.4f} deg; per period {sr["phase_rmse_deg"]:.3f} deg rms over {sr["n_phase"]} '
           f'periods, the reference\'s noise: standard error of the mean {se:.3f} deg); against the truth it is '
           f'{st["phase_bias_deg"]:+.4f} deg there (test {test_bias:+.4f} deg).']
    out.append(f'The corrected reference {"lags" if psd_err > 0 else "leads"} the truth by the error of its identified '
               f'delay, {abs(psd_err) * 1e9:.1f} ns = {abs(err_deg):.4f} deg of the motion period')
    bound = abs(err_deg) + 2 * se
    if abs(st['phase_bias_deg']) <= bound:
        out[-1] += (': the phase calibration inherits that error and the standard error above (the bias against the '
                    f'truth is within the delay error plus two standard errors, {bound:.3f} deg).')
    else:
        out[-1] += (f'; the bias against the truth exceeds that error plus two standard errors ({bound:.3f} deg): '
                    'neither explains it.')
    return ' '.join(out)


def sign_sentence(sg):
    """The sign study (start from minus the reference state): a filter 'converges to -theta' when
    its theta RMSE against -theta_true is lower than against +theta_true beyond the standard error
    of an RMSE over the periods scored."""
    conv = []
    for name in ('EKF', 'UKF'):
        a, b = sg[name], sg[name + '_unaligned']
        if claims.order(a['theta_rmse_rad'], b['theta_rmse_rad'], claims.rmse_se(max(b['n_periods'], 1))) == claims.LOWER:
            conv.append(name)
    if len(conv) == 2:
        verb = 'both filters converge to -theta'
    elif conv:
        verb = f'only the {conv[0]} converges to -theta'
    else:
        verb = 'neither filter converges to -theta'
    return ('Sign (SPEC 6.6): the estimators start from the reference state at the start of the test (theta_init, '
            f'omega_init from the delay- and bias-corrected PSD); started from minus it {verb} (theta RMSE against '
            '-theta_true below the one against +theta_true by more than its standard error). '
            f'Scored against -theta_true with the truth periods computed by the FMU on -theta_true: EKF phase RMSE '
            f'{sg["EKF"]["phase_rmse_deg"]:.4f} deg, theta RMSE {sg["EKF"]["theta_rmse_rad"]:.3e} rad; unaligned '
            f'(against +theta_true) theta RMSE {sg["EKF_unaligned"]["theta_rmse_rad"]:.3e} rad and '
            f'{sg["EKF_unaligned"]["n_paired"]} of {sg["EKF_unaligned"]["n_periods"]} periods paired. Every metric here '
            'aligns by the sign of the start state (the sign the reference gives).')


def convergence_sentence(prior, tab, converge=None):
    """The prior study: per start, the UKF's theta RMSE over the convergence window against the
    EKF's (a tie within the standard error of an RMSE over the window's periods), and after it
    against the table's (Table 5.3's) theta RMSE of the same filter (the same rule)."""
    converge = CONVERGE if converge is None else converge
    rows, ukf_lower, ekf_lower = [], [], []
    for pr in prior:
        e, u = pr['EKF'], pr['UKF']
        rows.append(f'start at {pr["value"]:g} x the reference state: theta RMSE EKF {e["theta_rmse_rad"]:.2e} / UKF '
                    f'{u["theta_rmse_rad"]:.2e} rad, phase {e["phase_rmse_deg"]:.4f} / {u["phase_rmse_deg"]:.4f} deg, '
                    f'amplitude {e["amplitude_rmse_deg"]:.4f} / {u["amplitude_rmse_deg"]:.4f} deg')
        n = max(min(e['n_phase'], u['n_phase']), 1)
        o = claims.order(u['theta_rmse_rad'], e['theta_rmse_rad'], claims.rmse_se(n))
        d = f'{pr["value"]:g} x ({_pct(claims.relative_difference(u["theta_rmse_rad"], e["theta_rmse_rad"]))})'
        if o == claims.LOWER:
            ukf_lower.append(d)
        elif o == claims.HIGHER:
            ekf_lower.append(d)
    last = prior[-1]
    n_win = last['EKF']['n_phase']
    text = (f'Convergence (study prior; the window of the first {converge * 1e3:.1f} ms, excluded from the table, '
            f'{n_win} periods; the prior covers the start error): ' + '; '.join(rows) + '. ')
    rule = f'beyond 1/√(2n) = {100 * claims.rmse_se(max(n_win, 1)):.0f} % of the EKF\'s, n the periods in the window'
    if ukf_lower:
        text += f'In the window the UKF\'s theta RMSE is lower than the EKF\'s from the start at {claims.join(ukf_lower)}'
        text += f', higher from {claims.join(ekf_lower)}' if ekf_lower else ''
        text += f' ({rule}; a tie elsewhere).'
    elif ekf_lower:
        text += f'In the window the UKF\'s theta RMSE is higher than the EKF\'s from the start at {claims.join(ekf_lower)} ({rule}; a tie elsewhere).'
    else:
        text += f'In the window the two filters\' theta RMSE tie from every start (no difference {rule}).'
    off = []
    for pr in prior:
        for name in ('EKF', 'UKF'):
            a, b = pr[name + '_after'], tab[name]
            if claims.order(a['theta_rmse_rad'], b['theta_rmse_rad'], claims.rmse_se(max(b['n_phase'], 1))) != claims.TIE:
                off.append(f'{name} from {pr["value"]:g} x')
    after = (f'from {last["value"]:g}: theta RMSE {last["EKF_after"]["theta_rmse_rad"]:.3e} / '
             f'{last["UKF_after"]["theta_rmse_rad"]:.3e} rad')
    if off:
        text += (f' Afterwards not every start gives the table\'s figures: {claims.join(off)} '
                 f'{"differs" if len(off) == 1 else "differ"} from the table\'s theta RMSE by more than its standard error '
                 f'({after}).')
    else:
        text += (f' Afterwards every start gives the table\'s figures (theta RMSE within the standard error; {after}).')
    if ukf_lower:
        text += (' This is where the UKF pays: while sigma_theta is comparable to theta0 its sigma points see the '
                 'curvature of the Gaussian that the EKF\'s linearisation misses.')
    else:
        text += ' The UKF does not pay here: no start leaves it ahead of the EKF while it converges.'
    return text


# ---- the section -----------------------------------------------------------------------------
def _fmt(x, f='.4g'):
    return format(x, f) if isinstance(x, (int, float, np.floating)) and math.isfinite(x) else str(x)


def _plots(out_dir, ident, rd, rec, mm):
    plt = pyplot()
    files = []
    # Fig. 5.7: the capacitance profile
    thc, cap = ident['_cap']
    fig, ax = plt.subplots(figsize=(7, 4.5))
    ax.plot(np.degrees(thc), cap * 1e12, '.', ms=1.5, alpha=0.4, label='ring-down: integrated TIA vs reference')
    ax.plot(np.degrees(mm['theta']), mm['c_hat'] * 1e12, 'r', lw=1.5, label='identified Gaussian')
    ax.plot(np.degrees(mm['theta']), mm['c_true'] * 1e12, 'k--', lw=1, label='plant truth (two Gaussians)')
    ax.set_xlabel('angle [deg]')
    ax.set_ylabel('C_s [pF]')
    ax.set_title('Fig. 5.7 (ours): capacitance profile')
    ax.legend(fontsize=8)
    files.append(save_figure(fig, os.path.join(out_dir, 'case_c_fig5_7_capacitance.png')))
    # Fig. 5.8: drive, angle, sensing output over 0.25 ms of the test
    k0 = rec['k_est']
    sl = slice(k0 + int(CONVERGE / C.TS), k0 + int((CONVERGE + 0.25e-3) / C.TS))
    t = (rec['t'][sl] - rec['t'][0]) * 1e3
    fig, axs = plt.subplots(3, 1, figsize=(8, 8), sharex=True)
    axs[0].plot(t, rec['v'][sl], 'k', lw=0.8)
    axs[0].set_ylabel('V_dr [V]')
    axs[1].plot(t, np.degrees(rec['theta'][sl]), 'k', lw=1.5, label='truth (MuJoCo)')
    for (fk, name), r, st in zip(FILTERS, rec['est'], ('r-', 'b--')):
        j = np.arange(sl.start, sl.stop) - k0
        # the present estimate at row k describes t_{k+1}: shift back one row to compare at t_k
        axs[1].plot(t[1:], np.degrees(r['theta'][j][:-1]), st, lw=0.8, label=name)
        thd = np.interp(rec['t'][sl] - ident['delay'], r['t_delayed'][np.isfinite(r['t_delayed'])],
                        r['theta_delayed'][np.isfinite(r['t_delayed'])])
        axs[2].plot(t, ident['a_cir'] * I.gauss(thd, ident['C0'], ident['theta0'], ident['Cb']) + ident['b_cir'], st, lw=0.8,
                    label=f'{name}: a_cir C(theta_hat(t - d)) + b_cir')
    axs[1].set_ylabel('angle [deg]')
    axs[1].legend(fontsize=8)
    axs[2].plot(t, rec['y'][sl], color='0.6', lw=0.6, label='y_cap (AmdmCircuit)', zorder=0)
    axs[2].set_ylabel('y_cap [V]')
    axs[2].set_xlabel('time [ms]')
    axs[2].legend(fontsize=7)
    axs[0].set_title('Fig. 5.8 (ours): drive, angle, sensing output')
    files.append(save_figure(fig, os.path.join(out_dir, 'case_c_fig5_8_estimates.png')))
    # Fig. 5.9: per-period amplitude and phase
    fig, axs = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
    ref = rec['est'][0]['ref_periods']
    tt = t_score(rec)
    ref = ref[ref[:, 0] >= tt]
    axs[0].plot((ref[:, 0] - rec['t'][0]) * 1e3, ref[:, 1], 'k.-', lw=1, label='truth')
    axs[1].plot((ref[:, 0] - rec['t'][0]) * 1e3, ref[:, 2], 'k.-', lw=1, label='truth')
    for (fk, name), r, st in zip(FILTERS, rec['est'], ('r.-', 'b.--')):
        p = r['periods']
        p = p[p[:, 0] >= tt]
        axs[0].plot((p[:, 0] - rec['t'][0]) * 1e3, p[:, 1], st, lw=0.7, ms=3, label=name)
        axs[1].plot((p[:, 0] - rec['t'][0]) * 1e3, p[:, 2], st, lw=0.7, ms=3, label=name)
    axs[0].set_ylabel('amplitude [deg]')
    axs[1].set_ylabel('phase [deg]')
    axs[1].set_xlabel('time [ms] (angle peak)')
    axs[0].legend(fontsize=8)
    axs[0].set_title('Fig. 5.9 (ours): per-period amplitude and phase')
    files.append(save_figure(fig, os.path.join(out_dir, 'case_c_fig5_9_amplitude_phase.png')))
    return files


#: the population's metrics (name, what, dissertation's value)
METRICS = [('ekf_phase', 'Table 5.3 EKF phase RMSE [deg]', TABLE_5_3['EKF']['phase']),
           ('ukf_phase', 'Table 5.3 UKF phase RMSE [deg]', TABLE_5_3['UKF']['phase']),
           ('ekf_amplitude', 'Table 5.3 EKF amplitude RMSE [deg]', TABLE_5_3['EKF']['amplitude']),
           ('ukf_amplitude', 'Table 5.3 UKF amplitude RMSE [deg]', TABLE_5_3['UKF']['amplitude'])]


def metrics(tab):
    """METRICS of a `table` (the report's headline and a population point alike)."""
    return dict(ekf_phase=tab['EKF']['phase_rmse_deg'], ukf_phase=tab['UKF']['phase_rmse_deg'],
                ekf_amplitude=tab['EKF']['amplitude_rmse_deg'], ukf_amplitude=tab['UKF']['amplitude_rmse_deg'])


def pipeline(quick, seed=1):
    """The population sweep's point: the identification experiments and training sweep, then the
    test sweep with both filters in the loop, on the device the FMUs carry (`memscosim.devices`).
    The process cache is keyed by the device too; a point clears its own entries after use."""
    try:
        return metrics(table(coupled_test(seed, quick)))
    finally:
        for k in [k for k in _CACHE if k[-1] == devices.key()]:
            del _CACHE[k]


def section(out_dir, quick=False, seed=1):
    """Runs case C and writes its plots and tables into out_dir; returns (markdown lines, params)."""
    os.makedirs(out_dir, exist_ok=True)
    t_wall = time.time()
    ident = identification(seed, quick)
    rd, ny, train = experiments(seed, quick)
    rec = coupled_test(seed, quick)
    tab = table(rec)
    truth = C.truth_design()
    mm = I.truth_profile_mismatch(ident, ident['cap_theta_range'])
    files = _plots(out_dir, ident, rd, rec, mm)
    L = ['## Case C: shared drive/sense electrodes, AMDM, EKF vs UKF', '',
         f'MicroScannerPlant (scanner_ch5, carrier {C.V_CARRIER} V) -> AmdmCircuit -> ScannerEstimator (EKF and UKF in the '
         f'loop) through fmpy at Ts = 1e-7 s; test sweep {SIZES[quick]["test"] * 1e3:.1f} ms from 31.10 kHz at 2.5 Hz/ms '
         f'(training sweep {SIZES[quick]["train"] * 1e3:.1f} ms, another plant seed); scored from '
         f'{(SETTLE + CONVERGE) * 1e3:.1f} ms on, against MuJoCo\'s angle. Period metrics of the estimate and of the truth '
         'come from the same FMU code (theta_ref).', '',
         '| estimator | theta RMSE [deg] | amplitude RMSE [deg] (dissertation) | phase RMSE [deg] (dissertation) | '
         'phase bias [deg] | periods | target phase |', '|---|---|---|---|---|---|---|']
    rows = []
    for name in ('EKF', 'UKF'):
        s = tab[name]
        L.append(f'| {name} | {s["theta_rmse_deg"]:.4f} | {s["amplitude_rmse_deg"]:.4f} ({TABLE_5_3[name]["amplitude"]}) | '
                 f'{s["phase_rmse_deg"]:.4f} ({TABLE_5_3[name]["phase"]}) | {s["phase_bias_deg"]:+.4f} | {s["n_phase"]} | '
                 f'{TARGET_PHASE_DEG} |')
        rows.append([name, s['theta_rmse_rad'], s['theta_rmse_deg'], s['amplitude_rmse_deg'], TABLE_5_3[name]['amplitude'],
                     s['phase_rmse_deg'], TABLE_5_3[name]['phase'], s['phase_bias_deg'], s['n_phase'], TARGET_PHASE_DEG])
    write_rows(os.path.join(out_dir, 'case_c_table5_3.csv'),
         ['filter', 'theta_rmse_rad', 'theta_rmse_deg', 'amplitude_rmse_deg', 'amplitude_rmse_deg_dissertation',
          'phase_rmse_deg', 'phase_rmse_deg_dissertation', 'phase_bias_deg', 'periods', 'target_phase_deg'], rows)
    e, u = tab['EKF'], tab['UKF']
    lin = linearity(rec, ident)
    verdict, kind = filter_verdict(e, u)
    d = TABLE_5_3
    L += ['', f'UKF/EKF: amplitude {u["amplitude_rmse_deg"] / e["amplitude_rmse_deg"]:.5f}, phase '
          f'{u["phase_rmse_deg"] / e["phase_rmse_deg"]:.5f} (dissertation {d["UKF"]["amplitude"] / d["EKF"]["amplitude"]:.3f}, '
          f'{d["UKF"]["phase"] / d["EKF"]["phase"]:.3f}). ' + verdict + ' '
          + linearity_explanation(kind, lin, math.sqrt(ident['R']), ident['lumped_fit_rms'], math.sqrt(ident['R_noise'])), '']
    # parameters
    ptab = [('J [kg m2]', ident['J'], truth['J'], I.TABLE_5_2['J'], 'design value (not identified)'),
            ('k [N m/rad] (mechanical)', ident['k'], truth['k_mech'], I.TABLE_5_2['k'], 'ring-down k_eff - V_bias^2 C0/theta0^2'),
            ('k_eff under 23.76 V [N m/rad]', ident['k_eff'], None, I.TABLE_5_2['k'], 'ring-down tail'),
            ('b [N m s/rad]', ident['b'], truth['b'], I.TABLE_5_2['b'], 'ring-down tail'),
            ('C0 [pF]', ident['C0'] * 1e12, None, 5.71, 'Gaussian fit (truth: two Gaussians 3 pF/0.03 rad + 3 pF/0.2 rad)'),
            ('theta0 [rad]', ident['theta0'], None, 0.2, 'Gaussian fit'),
            ('Cb [pF]', ident['Cb'] * 1e12, 9.79, 9.79, 'meter at rest - C0'),
            ('a_cir [V/pF]', ident['a_cir'] * 1e-12, None, -0.3574, 'steady-state training sweep'),
            ('b_cir [V]', ident['b_cir'], None, 6.3945, 'steady-state training sweep'),
            ('delay [us]', ident['delay'] * 1e6, None, None, f'lumped fit {ident["delay_lumped"] * 1e6:.3f} us, calibrated on the phase'),
            ('R [V2] (filters)', ident['R'], None, 1.92e-4, 'lumped-model residual on the training sweep'),
            ('R_noise [V2]', ident['R_noise'], 0.013856 ** 2, 1.92e-4, 'zero-motion record'),
            ('Q_theta [rad2/s4]', ident['Q_theta'], None, 1e11, 'EKF mean NIS = 1 on the training sweep'),
            ('PSD delay [us]', ident['psd_delay'] * 1e6, I.PSD.delay * 1e6, None, 'C(theta) single-valued'),
            ('PSD bias [rad]', ident['psd_bias'], I.PSD.bias, None, 'ring-down rest level')]
    L += ['| parameter | identified | plant truth | Table 5.2 | from |', '|---|---|---|---|---|']
    for n, a, b, c, how in ptab:
        L.append(f'| {n} | {_fmt(a, ".5g")} | {_fmt(b, ".5g") if b is not None else "-"} | '
                 f'{_fmt(c, ".5g") if c is not None else "-"} | {how} |')
    write_rows(os.path.join(out_dir, 'case_c_parameters.csv'), ['parameter', 'identified', 'truth', 'table_5_2', 'from'],
         [[n, a, b, c, how] for n, a, b, c, how in ptab])
    L += ['', f'Gaussian fit against the plant\'s truth profile over |theta| <= {mm["theta_max"]:.4f} rad: rms '
          f'{mm["rms_shape"] * 1e12:.4f} pF, max {mm["max_shape"] * 1e12:.4f} pF (offset removed; with offset rms '
          f'{mm["rms_abs"] * 1e12:.4f} pF); fit residual on the ring-down data {ident["cap_fit_rms"] * 1e12:.4f} pF; '
          f'lumped-model residual on the training sweep {ident["lumped_fit_rms"] * 1e3:.2f} mV rms against the '
          f'circuit noise {math.sqrt(ident["R_noise"]) * 1e3:.2f} mV — '
          f'{mismatch_clause(ident["lumped_fit_rms"], math.sqrt(ident["R_noise"]))}.', '']
    # where the phase bias comes from: the delay is calibrated against the corrected reference on
    # the training sweep; the same EKF scored against the truth there shows what the reference's
    # own calibration (its identified delay) leaves
    i0 = int(round(SETTLE / C.TS))
    th0, om0 = I.initial_state(train, i0, ident['psd_delay'], ident['psd_bias'])
    rt = C.replay(train, I.estimator_params(ident, 1, theta_init=th0, omega_init=om0, **P_INIT), i0)
    st = C._score_periods(rt['periods'], rt['ref_periods'], train['t'][i0] + CONVERGE, train['t'][-1], math.nan, math.nan)
    thc = I.corrected_ref(train['theta_psd'], ident['psd_delay'], ident['psd_bias'])
    rr = C.replay(train, I.estimator_params(ident, 1, theta_init=th0, omega_init=om0, **P_INIT), i0, theta_ref=thc)
    sr = C._score_periods(rr['periods'], rr['ref_periods'], train['t'][i0] + CONVERGE, train['t'][-1], math.nan, math.nan)
    t_m = 2.0 / C.band()[0]
    L += [phase_bias_sentence(sr, st, tab['EKF']['phase_bias_deg'], I.PSD.delay - ident['psd_delay'], t_m), '']
    se_cal = sr['phase_rmse_deg'] / math.sqrt(max(sr['n_phase'], 1))
    headline = dict(metrics=metrics(tab), records=(
        f"training sweep {SIZES[quick]['train'] * 1e3:.1f} ms ({sr['n_phase']} periods: the delay calibration's standard "
        f"error {se_cal:.3f}°), test sweep {SIZES[quick]['test'] * 1e3:.1f} ms ({tab['EKF']['n_phase']} periods scored)"),
        delay_calibration_se_deg=se_cal)
    params = dict(headline=headline, seed=seed, seeds=seeds(seed), quick=quick, sizes=SIZES[quick],
                  psd=dict(delay=I.PSD.delay, bias=I.PSD.bias, sigma=I.PSD.noise), settle=SETTLE,
                  converge=CONVERGE, identified={k: (float(v) if isinstance(v, (int, float, np.floating)) else v)
                                                 for k, v in ident.items() if not k.startswith('_') and k != 'Q_trace'},
                  table_5_3={k: {m: float(x) for m, x in v.items()} for k, v in tab.items()},
                  train_phase_bias_vs_truth_deg=st['phase_bias_deg'], train_phase_bias_vs_reference_deg=sr['phase_bias_deg'],
                  linearity=lin)
    # studies
    studies = dict(sign=[1, -1], bypass=[0, 1], prior=[1.0, 0.5, 0.25, 0.1], sampling=[1e6, 2e6, 5e6, 10e6],
                   carrier=[3.0, 6.0] if quick else [1.5, 3.0, 6.0, 12.0])
    res = {}
    for kind, values in studies.items():
        res[kind] = []
        for v in values:
            res[kind].append(study_point(kind, v, seed, quick))
    srows = []
    for kind, pts in res.items():
        for p in pts:
            for name in [k for k in p if k.startswith(('EKF', 'UKF'))]:
                s = p[name]
                srows.append([kind, p['value'], name, s['theta_rmse_rad'], s['amplitude_rmse_deg'], s['phase_rmse_deg'],
                              s['phase_bias_deg'], s['n_phase']])
    write_rows(os.path.join(out_dir, 'case_c_studies.csv'),
         ['study', 'value', 'filter', 'theta_rmse_rad', 'amplitude_rmse_deg', 'phase_rmse_deg', 'phase_bias_deg', 'periods'], srows)
    L += ['| study | value | EKF theta / amplitude / phase RMSE | UKF theta / amplitude / phase RMSE |', '|---|---|---|---|']
    for kind, pts in res.items():
        for p in pts:
            for suffix in ('', '_semi') if kind == 'sampling' else ('',):
                cells = []
                for name in ('EKF', 'UKF'):
                    s = p[name + suffix]
                    cells.append('diverged (step refused)' if s.get('failed') else
                                 f'{s["theta_rmse_deg"]:.4f} deg / {s["amplitude_rmse_deg"]:.4f} deg / {s["phase_rmse_deg"]:.4f} deg '
                                 f'({s["n_phase"]} periods)')
                label = kind + (' (semi-implicit Euler)' if suffix else '')
                L.append(f'| {label} | {p["value"]:g} | {cells[0]} | {cells[1]} |')
    L += ['', sign_sentence(res['sign'][1]), '']
    L += [convergence_sentence(res['prior'], tab), '']
    bp = res['bypass'][1]
    L += [f'Bypass: a DC transimpedance readout of the same electrodes under the same drive carries a feedthrough '
          f'R_f dV/dt (C_s + C_p) of {bp["feedthrough_rms_V"]:.3f} V rms against a motion signal R_f V C_s\' omega of '
          f'{bp["motion_rms_V"]:.3f} V rms; the lumped model identified on it the same way leaves '
          f'{bp["ident"]["lumped_fit_rms"]:.3f} V rms (AMDM: {ident["lumped_fit_rms"]:.4f} V), and the filters reach a '
          f'phase RMSE of {bp["EKF"]["phase_rmse_deg"]:.3f} deg (EKF) / {bp["UKF"]["phase_rmse_deg"]:.3f} deg (UKF), '
          f'amplitude RMSE {bp["EKF"]["amplitude_rmse_deg"]:.3f} / {bp["UKF"]["amplitude_rmse_deg"]:.3f} deg.', '']
    L += [f'Plots: {", ".join(files)}; tables: case_c_table5_3.csv, case_c_parameters.csv, case_c_studies.csv. '
          f'Wall time {time.time() - t_wall:.0f} s.', '']
    params['studies'] = {k: [jsonable(p) for p in v] for k, v in res.items()}
    with open(os.path.join(out_dir, 'case_c_params.json'), 'w') as fh:
        json.dump(jsonable(params), fh, indent=1)
    return L, params


#: this run's identified ScannerEstimator (UKF) parameters, for the case C SSP package
ESTIMATOR_FILE = os.path.join(RESULTS, 'case_c_estimator_params.json')
#: what that file must hold (case_c.ident.estimator_params)
ESTIMATOR_KEYS = ('J', 'k', 'b', 'C0', 'theta0', 'Cb', 'a_cir', 'b_cir', 'R', 'delay', 'Q_theta', 'filter', 'euler')


def report_section(out_dir, quick=False, scheduler=None, workers=None):
    """The main report's case C section: `section` with seed 1 (its studies run in this process:
    each point reuses the section's identification and plant runs, which a per-process cache
    holds); also writes the identified UKF parameters to ESTIMATOR_FILE for the SSP package."""
    md, params = section(out_dir, quick)
    est = I.estimator_params(identification(1, quick), 2)
    os.makedirs(RESULTS, exist_ok=True)
    with open(ESTIMATOR_FILE, 'w') as fh:
        json.dump({k: (float(v) if isinstance(v, (int, float)) and not isinstance(v, bool) else v) for k, v in est.items()},
                  fh, indent=1)
    return md, params


def estimator_file_params():
    """The ScannerEstimator parameters of ESTIMATOR_FILE (a MissingIdentification naming the file
    if this run has not written it)."""
    p = read_identification(ESTIMATOR_FILE, 'written by the case C report section (case_c.report.report_section, '
                                            'or ./run report)')
    require(p, ESTIMATOR_KEYS, ESTIMATOR_FILE)
    for k in ('filter', 'euler'):
        p[k] = int(p[k])
    return p


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--quick', action='store_true')
    ap.add_argument('--out', default=RESULTS)
    ap.add_argument('--seed', type=int, default=1)
    a = ap.parse_args()
    lines, _ = section(a.out, a.quick, a.seed)
    print('\n'.join(lines))


if __name__ == '__main__':
    main()
