"""Case A in-situ gyro calibration against the MuJoCo stage (SPEC §4.4; issue 5;
python/memscosim/case_a/calib.py) at 22.9 and 35.7 C, the coupled PiezoStagePlant ->
ParallelPlateSensor -> StageEstimator chain through fmpy.

Per temperature: the estimator is identified at that temperature from its own training records
(the session's case_a_identified(T): ring-down, stepped sine + output-error fit, 0.4 s bias on/off
pair, zero-input record); then, on the test seeds,
  - a 40 ms test record scores the stage estimate (omega RMSE, alpha, beta of omega_est =
    alpha omega + beta, Table 3.5);
  - three calibration trials at 1700 Hz, 1.0 / 1.15 / 1.3 V, 160 ms each (bias on/off pair):
    peak-to-peak with +-15-sample averaging, least-squares scale factor and bias of the on-stage
    gyro (gyro_y) by the stage's estimate and by the corrected LDV (Table 3.6).
Noise levels (documented in case_a.ident): sensor 1e-4 V per channel and sample, feedthrough
k_ft 2e-8 s, LDV 0.02 rad/s + 0.15 rad/s bias + 6.9 us delay, gyro 0.1 dps + 16-bit quantisation.

On the stage with the ideal drive (case_a.cosim.IDEAL_DRIVE, the estimator's model holds; the
pipeline's default PZT amplifier: tests/test_case_a_amplifier.py).
Asserted (the issue's thresholds, ours, not the dissertation's): |alpha - 1| <= 1e-3; the RMS over
both temperatures of (SF by stage - SF by LDV) <= 286 ppm; the LDV-based SF is the plant gyro's
(1.00000 at 22.9 C, the -5.43 % shift at 35.7 C) to 1e-3 (the pp procedure itself is sound); the
stage-calibrated SF removes the -5.43 % shift to within 286 ppm of the gyro's true-rate SF; the
gap change of the sensor (dDn_dT = 10 nm/K: +0.128 um over 12.8 K) shows in the identified D_n of
every channel and shortens the crest-to-trough spacing lambda. How well one identification resolves
the change, measured on two noise realisations of the 1/f banks (the polar and the ziggurat sampler,
the same seeds; channels 1A 1B 2A 2B): +106 +154 +120 +137 nm and +143 +152 +128 +51 nm, a scatter
of 32 nm (25 % of the change) per channel. Asserted at three times that: every channel's change
within 75 % of the plant's, the four channels' mean within 40 % (3 x 32 nm / sqrt 4).
The trials and identification records use the same noise seeds at both temperatures, so the two
temperatures' figures are correlated: they are not two independent looks.
"""
import math

import numpy as np
import pytest

from memscosim.case_a.calib import DISSERTATION, calibrate, format_calibration
from memscosim.case_a.cosim import IDEAL_DRIVE
from memscosim.case_a.ident import CH, TRUE_FOR_REPORT, evaluate, load_params

SF_TRUE = {22.9: 1.0, 35.7: 1.0 * (1 - 4.2414e-3 * 12.8)}  # README gyro table, for the assertions only
AMPS = (1.0, 1.15, 1.3)


@pytest.fixture(scope='module')
def results(case_a_identified):
    res = {}
    for T in (22.9, 35.7):
        p, rep = case_a_identified(T)
        est = load_params(rep['path'])
        ev = evaluate(est, temperature=T, plant=IDEAL_DRIVE)
        params = dict(estimator=est, ldv_delay=rep['ldv_delay'], ldv_bias=rep['ldv_bias'])
        cal = calibrate(params, T, amps=AMPS, plant=IDEAL_DRIVE)
        res[T] = dict(p=p, rep=rep, ev=ev, cal=cal)
        print(f"\n{T} C test set (40 ms, 1.2 V): omega RMSE {ev['rmse']:.4f} rad/s of {ev['amp']:.2f}, alpha "
              f"{ev['alpha']:.5f}, beta {ev['beta']:+.4f} rad/s (dissertation 0.1140 rad/s, 1.0008, -0.0207 rad/s)")
        for t in cal['trials']:
            print(f"   {t['amp']:.2f} V: pp gyro {t['pp_gyro']:.4f}, stage {t['pp_stage']:.4f}, LDV {t['pp_ldv']:.4f}, "
                  f"true {t['pp_truth']:.4f} rad/s (stage/true - 1 = {1e6 * (t['pp_stage'] / t['pp_truth'] - 1):+.0f} ppm)")
    cals = [res[22.9]['cal'], res[35.7]['cal']]
    print('\n' + format_calibration(cals))
    return res


def test_stage_estimate_on_the_test_set(results):
    for T, r in results.items():
        assert abs(r['ev']['alpha'] - 1) <= 1e-3, (T, r['ev']['alpha'])
        assert r['ev']['rmse'] < 0.01 * r['ev']['amp']


def test_scale_factor_by_stage_matches_the_ldv_within_286_ppm_rms(results):
    ppm = [results[T]['cal']['ppm'] for T in (22.9, 35.7)]
    rms = math.sqrt(np.mean(np.square(ppm)))
    print(f"scale-factor difference {ppm[0]:+.0f} / {ppm[1]:+.0f} ppm, RMS {rms:.0f} ppm "
          f"(dissertation {DISSERTATION['ppm_22_9']:+.0f} / {DISSERTATION['ppm_35_7']:+.0f}, RMS {DISSERTATION['ppm_rms']:.0f})")
    assert rms <= 286


def test_ldv_procedure_and_the_temperature_shift_removed(results):
    for T, r in results.items():
        c = r['cal']
        assert abs(c['sf_ldv'] - SF_TRUE[T]) < 1e-3, (T, c['sf_ldv'])
        # the stage calibration recovers the gyro's scale factor (vs its true-rate one) at both temperatures
        assert abs(c['sf_stage'] / c['sf_truth'] - 1) <= 286e-6, (T, c['sf_stage'], c['sf_truth'])
    shift = results[35.7]['cal']['sf_stage'] / results[22.9]['cal']['sf_stage'] - 1
    print(f"SF shift 22.9 -> 35.7 C by stage {100 * shift:+.3f} % (dissertation {100 * (DISSERTATION['sf_ldv'][1] - 1):+.2f} %)")
    assert abs(shift - (SF_TRUE[35.7] - 1)) < 286e-6 * 2


def test_gap_change_shows_in_identified_D_n_and_lambda(results):
    expect = TRUE_FOR_REPORT['dDn_dT'] * (35.7 - 22.9)
    changes = []
    for c in CH:
        d = results[35.7]['p'][f'D_n_{c}'] - results[22.9]['p'][f'D_n_{c}']
        lam0, lam1 = results[22.9]['rep']['lambda_meas'][c], results[35.7]['rep']['lambda_meas'][c]
        print(f"  {c}: D_n {1e6 * results[22.9]['p'][f'D_n_{c}']:.4f} -> {1e6 * results[35.7]['p'][f'D_n_{c}']:.4f} um "
              f"(change {1e9 * d:+.1f} nm, plant {1e9 * expect:+.1f} nm); lambda {1e6 * lam0:.3f} -> {1e6 * lam1:.3f} us")
        assert abs(d / expect - 1) < 0.75, c
        assert lam1 < lam0, c
        changes.append(d)
    assert abs(np.mean(changes) / expect - 1) < 0.40, changes
