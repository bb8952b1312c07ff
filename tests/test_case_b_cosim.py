"""Case B end to end through fmpy: MicroScannerPlant (scanner_ch4, MuJoCo) -> CombSensor ->
ThresholdEstimator (hybrid = false: EKF; hybrid = true: HYB), with the estimator's parameters
identified from simulated experiments (memscosim.case_b.ident), never read from the plant.

What this test runs (CI size, about a minute): the 1600 -> 1258 Hz sweep and hold once (its end
state cached in build/results as a serialised FMU state), a zero-input record, 2 training trials
for the identification, and 2 test trials of 80 ms after the cut (the full 4 segments). One test
trial runs the estimators inside the chain and is checked bit-for-bit against the replay of its
recorded inputs, which the other trial uses. The main report (`memscosim.case_b.report`,
`./run report`) runs 3 training and all 10 test trials, the variants (exact discretisation,
Eq. 70 literal, Table 4.1 literal) and the parametric studies.

Printed: identified parameters beside the truth, per-segment and overall theta_RMSE and
theta_RMSE,th for EKF and HYB beside Table 4.3, the detection-error statistics (KS test) and
Canny's prediction beside the measured variance.
"""
import math

import numpy as np
import pytest

from memscosim.case_b import cosim as C
from memscosim.case_b import ident as I
from memscosim.case_b import report as R

pytestmark = pytest.mark.filterwarnings('ignore::RuntimeWarning')


@pytest.fixture(scope='module')
def experiment():
    state = C.hold_state(1)
    train = [C.run_trial(t, state=state) for t in I.TRAIN_TRIALS[:2]]
    ident, diag = I.identify(train, I.zero_input_record())
    d, off = ident['psd_delay'], ident['psd_offset']
    base = I.estimator_params(ident)
    recs, runs = [], []
    for t in (1, 2):
        probe = C.run_trial(t, state=state)
        init = I.init_from_reference(probe, d, off)
        ps = [dict(base, hybrid=False, **init), dict(base, hybrid=True, **init)]
        if t == 1:
            rec = C.run_trial(t, estimators=ps, state=state)     # the estimators in the chain
            for a, b in (('truth_theta', 'truth_theta'), ('y', 'y')):
                assert np.array_equal(rec[a], probe[b]), 'a trial is not reproducible from its seeds'
            out = [(rec['est'][i], rec['events'][i], rec['count'][i]) for i in range(2)]
            rep = [C.replay(rec, p) for p in ps]
            for (e1, v1, c1), (e2, v2, c2) in zip(out, rep):
                assert np.array_equal(e1, e2, equal_nan=True) and np.array_equal(v1, v2) and np.array_equal(c1, c2), \
                    'replaying the recorded inputs differs from the estimator in the chain'
        else:
            rec = probe
            out = [C.replay(rec, p) for p in ps]
        recs.append(rec)
        runs.append(out)
    return dict(ident=ident, recs=recs, runs=runs)


def test_identification_beside_truth(experiment):
    ident = experiment['ident']
    tr = I.TRUTH_FOR_REPORT
    rows = [('f_n [Hz]', ident['f_n'], tr['f_n_free'], 1e-3), ('zeta', ident['zeta'], tr['zeta'], 0.03),
            ('theta_th [rad]', ident['theta_th'], tr['theta_th'], 0.15), ('sigma_n [V]', math.sqrt(ident['R_cap']), tr['sigma_n'], 0.05),
            ('PSD delay [s]', ident['psd_delay'], tr['psd_delay'], 0.03), ('PSD bias [rad]', ident['psd_offset'], tr['psd_bias'], 0.2)]
    print('\nidentified vs truth (tolerance of the check)')
    for name, a, b, tol in rows:
        print(f'  {name:16s} {a:.6g}  truth {b:.6g}  error {100 * (a / b - 1):+.3f} %  (tol {100 * tol:g} %)')
    for name, a, b, tol in rows:
        assert abs(a / b - 1) < tol, name
    print(f"  R_theta_th {ident['R_theta_th']:.3e} rad^2, Q_omega {ident['Q_omega']:g}, floor {ident['dog_min_response']:.3e}")
    # the truth is the logistic gain, not the estimator's Gaussian: the best Gaussian misses its
    # y_cap gain h(theta) by ~18 % RMS over the motion (measured; the family's error, which the
    # filters live with), and it is the best the family gives: within 25 %, and not 0
    err = I.gain_fit_error(ident)
    slope = I.gain_slope(dict(profile=1, R_s=I.DESIGN['R_s'], V_bias=I.DESIGN['V_bias'], C0=ident['C0'], theta0=ident['theta0']))
    print(f"  y_cap gain over +-0.16 rad: fit vs truth {100 * err:.1f} % RMS; slope at theta_th {slope:.4f} vs the truth's "
          f"{tr['gain_slope']:.4f} V s/rad^2")
    assert C.SENSOR['profile'] == 2 and C.SENSOR['k_ft'] > 0, 'Table 4.3 runs on a truth richer than the estimator'
    assert 0.05 < err < 0.25, err


def test_table_4_3_hyb_beats_ekf(experiment):
    res = {'EKF': [], 'HYB': []}
    for rec, out in zip(experiment['recs'], experiment['runs']):
        ev = out[1][1]
        for name, (est, _, _) in zip(res, out):
            res[name].append(R.trial_errors(rec, est, ev))
        assert out[1][2][-1] == out[0][2][-1] > 60, 'both run the same detector; ~77 crossings per trial expected'
    tab = R.table(res, 'HYB')
    th = {k: np.sqrt(sum(r[2] for r in v) / sum(r[3] for r in v)) for k, v in res.items()}
    snr = np.mean([C.segment_snr(r) for r in experiment['recs']], axis=0)
    red = R.reduction(tab['EKF']['rmse'], tab['HYB']['rmse'])
    red_th = R.reduction(th['EKF'], th['HYB'])
    print('\ntheta RMSE [rad], 2 trials (Table 4.3 of the dissertation beside)')
    print('              ' + '  '.join(f'SNR {x:5.1f}' for x in snr) + '   overall')
    for name in ('EKF', 'HYB'):
        print(f'  ours {name}  ' + '  '.join(f'{x:9.5f}' for x in tab[name]['rmse']))
        print(f'  diss {name}  ' + '  '.join(f'{x:9.4f}' for x in R.TABLE_4_3[name]))
    print('  reduction ' + '  '.join(f'{x:+8.1f}%' for x in red) + '   (dissertation 6.9 21.4 27.6 30.3 15.1 %)')
    print('  RMSE,th EKF ' + ' '.join(f'{x:.5f}' for x in th['EKF']) + ' HYB ' + ' '.join(f'{x:.5f}' for x in th['HYB'])
          + ' reduction ' + ' '.join(f'{x:+.1f}%' for x in red_th))
    # the acceptance of the issue: HYB beats EKF overall and in the two noisiest segments
    assert red[4] > 0.0 and red[2] > 0.0 and red[3] > 0.0, red


def test_detection_error_statistics(experiment):
    from scipy import stats
    ident = experiment['ident']
    e = []
    for rec, out in zip(experiment['recs'], experiment['runs']):
        est, ev, _ = out[1]
        x = I.detection_errors(rec, est, ev, ident['psd_delay'], ident['psd_offset'], ident['theta_th'])
        seg = np.minimum(((x[:, 0] - rec['t_cut']) / 0.02).astype(int), 3)
        e.append(np.column_stack([x, seg]))
    e = np.concatenate(e)
    print('\ndetection errors against the truth: segment n mean/var e_t [us, us^2] mean/var e_theta [mrad, rad^2] KS p')
    for s in range(3):
        d = e[e[:, 6] == s]
        ks = stats.kstest((d[:, 4] - d[:, 4].mean()) / d[:, 4].std(), 'norm').pvalue
        print(f'  {s + 1} {len(d):3d} {np.nanmean(d[:, 3]) * 1e6:+.3f} {np.nanvar(d[:, 3]) * 1e12:9.3f} '
              f'{d[:, 4].mean() * 1e3:+.4f} {d[:, 4].var():.3e} {ks:.3f}')
        assert len(d) >= 40
    # Canny (Eq. 65) at the baseline of Table 4.2 beside the simulated variance of the same setting
    pt = R.study_point('fs_x1', 500e3, 0, params=experiment['ident'])   # this test's identification
    print(f"  Canny var(e_theta) at 500 kHz, 0.15 rad: predicted {pt['canny_theta']:.3e}, simulated {pt['var_theta']:.3e} rad^2 "
          f"({pt['n']} detections)")
    assert 0.5 < pt['var_theta'] / pt['canny_theta'] < 2.0
    # the first segment's e_theta is normal at the 1 % level (Fig. 4.9)
    d = e[e[:, 6] == 0, 4]
    assert stats.kstest((d - d.mean()) / d.std(), 'norm').pvalue > 0.01


def test_studies_detect_with_the_estimators_detector():
    """The detector of the parametric studies (`cosim.detect`: the ThresholdEstimator FMU with
    hybrid = false and its filter held at rest) reports exactly the crossings the estimator of
    the co-simulation reports with the same detector settings, one per crossing of theta_th; its
    kernel (`cosim.detector_kernel`, read from the FMU) is the normalised DOG of dog.rs (ramp gain
    1, antisymmetric, 2 D + 1 = 103 taps at sigma 15)."""
    n = 20_000
    t = np.arange(n) * C.TS
    w = 2 * math.pi * 625.0
    th, om = 0.15 * np.sin(w * t), 0.15 * w * np.cos(w * t)
    sigma_n = C.SENSOR['noise_sigma']
    y = C.clean_y(th, om) + np.random.default_rng(3).normal(0.0, sigma_n, n)
    g = C.detector_kernel(C.TS, 400, 15.0)
    o = np.arange(len(g)) - len(g) // 2
    assert len(g) == 103 and abs(np.sum(-o * g) - 1.0) < 1e-12 and np.allclose(g, -g[::-1], rtol=0, atol=1e-15)
    floor = I.FLOOR_K * sigma_n * math.sqrt(np.sum(g * g))
    times = C.detect(y, C.detector_params(C.TS, 400, 15.0, floor))
    rec = dict(v=np.zeros(n), y=y, n_pre=0, t_cut=0.0)
    est, ev, _ = C.replay(rec, dict(dog_width=400, dog_sigma=15.0, dog_min_response=floor, hybrid=False))
    assert np.array_equal(times, est[ev, C.EST_OUT.index('threshold_time')])
    z = np.nonzero(np.diff(np.sign(th - C.SENSOR['theta_th'])))[0] * C.TS
    inside = z[(z > 300 * C.TS) & (z < t[-1] - 300 * C.TS)]
    assert len(times) == len(inside)
    assert np.max(np.abs(times - inside)) < 20 * C.TS


def test_the_feedthrough_shows_while_the_drive_runs_and_not_after_the_cut():
    """Table 4.3's truth carries a drive feedthrough (k_ft = 1e-8 s) behind the drive amplifier
    (1 MHz): without noise, y_cap minus the comb's own signal is k_ft times the electrodes' dV/dt
    before the cut (a few mV at the driven motion) and below the converter's LSB after it (the
    amplifier's decay, tau = 0.16 us, is over within the first 2 us sample)."""
    rec = C.run_trial(1, record=2e-3, sensor=dict(noise_sigma=0.0))
    resid = rec['y'] - C.clean_y(rec['truth_theta'], rec['truth_omega'])
    n0 = rec['n_pre']
    dv = np.gradient(rec['v'][:n0], C.TS)        # the command's rate; the amplifier lags it by 0.16 us
    ft = C.SENSOR['k_ft'] * dv
    lsb = 2 * 2.0 / 2 ** 16
    before, after = resid[5:n0 - 5], resid[n0 + 1:]
    print(f"\nfeedthrough before the cut: rms {np.sqrt(np.mean(before ** 2)) * 1e3:.3f} mV (k_ft dV/dt rms "
          f"{np.sqrt(np.mean(ft[5:-5] ** 2)) * 1e3:.3f} mV); after the cut max {np.max(np.abs(after)) * 1e6:.1f} uV")
    assert np.sqrt(np.mean(ft[5:-5] ** 2)) > 1e-3
    assert np.sqrt(np.mean((before - ft[5:-5]) ** 2)) < 0.05 * np.sqrt(np.mean(ft[5:-5] ** 2)) + lsb
    assert np.max(np.abs(after)) < lsb
