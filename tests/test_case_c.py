"""Case C end to end through fmpy (issue 7's Must-show): MicroScannerPlant (scanner_ch5) ->
AmdmCircuit -> ScannerEstimator (EKF and UKF in the loop), with the parameters identified from
simulated experiments.

What this test runs (CI size, `case_c.report` with quick=True, about 2 min on 2 cores): the 65 ms
climb to the locked resonance (once per plant seed and carrier), an 8 ms ring-down under the
23.76 V DC bias, a 1 ms zero-motion record, a 2.3 ms training sweep and a 3.3 ms test sweep from
31.10 kHz at 2.5 Hz/ms (the first 3.3 ms of the report's 20 ms sweep through the band), scored over
its last 2.5 ms (39 motion periods); the studies with the sampling rates 1, 2, 5, 10 MHz, the
carrier at 3 V beside 6 V, the sign flip and the DC-transimpedance bypass on those records. The
report (`python -m memscosim.case_c.report`, full) runs 20 ms training and test sweeps (the whole
band) and the carrier at 1.5, 3, 6, 12 V. The bounds below are wide margins on what was measured;
the figures are printed beside Table 5.3 as measured.
"""
import math

import pytest

from memscosim.case_c import cosim as C
from memscosim.case_c import ident as I
from memscosim.case_c import report as R


@pytest.fixture(scope='module')
def base():
    ident = R.identification(1, True)
    rec = R.coupled_test(1, True)
    return ident, rec, R.table(rec)


def test_table_5_3_through_fmpy(base):
    ident, rec, tab = base
    amp = math.degrees(max(abs(rec['theta'].max()), abs(rec['theta'].min())))
    print(f'\ncase C test sweep (motion amplitude {amp:.3f} deg, {rec["t"][-1] - rec["t"][0]:.4f} s):')
    print(f'{"":4} {"theta RMSE":>14} {"amplitude RMSE":>22} {"phase RMSE":>22}  (dissertation; target phase {R.TARGET_PHASE_DEG} deg)')
    for name in ('EKF', 'UKF'):
        s = tab[name]
        d = R.TABLE_5_3[name]
        print(f'{name:4} {s["theta_rmse_deg"]:10.4f} deg {s["amplitude_rmse_deg"]:9.4f} deg ({d["amplitude"]:5.2f}) '
              f'{s["phase_rmse_deg"]:9.4f} deg ({d["phase"]:5.2f})  phase bias {s["phase_bias_deg"]:+.4f} deg, '
              f'{s["n_phase"]} periods')
    e, u = tab['EKF'], tab['UKF']
    print(f'UKF/EKF: amplitude {u["amplitude_rmse_deg"] / e["amplitude_rmse_deg"]:.5f}, phase '
          f'{u["phase_rmse_deg"] / e["phase_rmse_deg"]:.5f} (Table 5.3: 0.125, 0.214)')
    for name in ('EKF', 'UKF'):
        s = tab[name]
        assert s['n_phase'] >= 30, s
        assert s['theta_rmse_rad'] < 0.05 * math.radians(amp), s
        assert s['amplitude_rmse_deg'] < 0.5 and s['phase_rmse_deg'] < 2.0, s
        r = rec['est'][0 if name == 'EKF' else 1]
        assert r['ekf_fallbacks'][-1] == 0
    # measured: the UKF equals the EKF to ~1e-4 here (see case_c.report: the sigma points sit
    # where the identified Gaussian is locally linear); it must at least not lose
    assert u['phase_rmse_deg'] <= 1.01 * e['phase_rmse_deg'] and u['amplitude_rmse_deg'] <= 1.01 * e['amplitude_rmse_deg']


def test_identified_parameters_beside_truth(base):
    ident, _, _ = base
    truth = C.truth_design()
    mm = I.truth_profile_mismatch(ident, ident['cap_theta_range'])
    print(f'\nidentified (truth | Table 5.2): k {ident["k"]:.5e} ({truth["k_mech"]:.5e} | 1.10e-4) N m, k_eff under '
          f'23.76 V {ident["k_eff"]:.5e}, b {ident["b"]:.4e} ({truth["b"]:.4e} | 5.95e-12), J {ident["J"]:.3e} (design)')
    print(f'Gaussian C0 {ident["C0"] * 1e12:.4f} pF, theta0 {ident["theta0"]:.5f} rad, Cb {ident["Cb"] * 1e12:.4f} pF '
          f'(Table 5.2: 5.71 pF, 0.2 rad, 9.79 pF; truth: 3 pF/0.03 rad + 3 pF/0.2 rad + 9.79 pF)')
    print(f'a_cir {ident["a_cir"] * 1e-12:.4f} V/pF, b_cir {ident["b_cir"]:.4f} V (Table 5.2: -0.3574, 6.3945), delay '
          f'{ident["delay"] * 1e6:.3f} us (lumped fit {ident["delay_lumped"] * 1e6:.3f} us), R {ident["R"]:.4e} V2 '
          f'(circuit noise {ident["R_noise"]:.4e}), Q_theta {ident["Q_theta"]:.3e} (Table 5.2: 1e11)')
    print(f'Gaussian fit vs truth profile over +-{mm["theta_max"]:.4f} rad: rms {mm["rms_shape"] * 1e12:.4f} pF, max '
          f'{mm["max_shape"] * 1e12:.4f} pF; PSD delay {ident["psd_delay"] * 1e6:.3f} us (0.8), bias {ident["psd_bias"]:.3e} (2e-4)')
    assert abs(ident['k'] / truth['k_mech'] - 1) < 0.01
    assert abs(ident['b'] / truth['b'] - 1) < 0.02
    # the reference's delay from the ring-down (C(theta) single-valued): within 5 ns of the
    # instrument's 0.8 us (measured: 0.2 ns; 26-33 ns short with the SPEC's first-order circuit
    # inputs, whose rate lag shifted the integrated capacitance — AmdmCircuit input_order)
    assert abs(ident['psd_delay'] - I.PSD.delay) < 5e-9 and abs(ident['psd_bias'] - I.PSD.bias) < 2e-5
    assert abs(ident['R_noise'] / 0.013856 ** 2 - 1) < 0.1
    assert mm['rms_shape'] < 0.1e-12
    assert 15e-6 < ident['delay'] < 20e-6


def test_sign_ambiguity():
    p = R.study_point('sign', -1, 1, quick=True)
    q = R.study_point('sign', 1, 1, quick=True)
    for name in ('EKF', 'UKF'):
        a, u, ok = p[name], p[name + '_unaligned'], q[name]
        print(f'\n{name} started at -x_ref: aligned (vs -theta) theta {a["theta_rmse_rad"]:.3e} rad, amplitude '
              f'{a["amplitude_rmse_deg"]:.4f} deg, phase {a["phase_rmse_deg"]:.4f} deg; unaligned theta '
              f'{u["theta_rmse_rad"]:.3e} rad, {u["n_paired"]}/{u["n_periods"]} periods paired; right sign: '
              f'{ok["phase_rmse_deg"]:.4f} deg')
        assert a['theta_rmse_rad'] < 1.5 * ok['theta_rmse_rad']
        assert abs(a['amplitude_rmse_deg'] - ok['amplitude_rmse_deg']) < 0.05
        assert a['phase_rmse_deg'] < 2.0
        assert u['theta_rmse_rad'] > 20 * a['theta_rmse_rad']


def test_bypassing_the_amdm_chain_degrades_the_estimate(base):
    _, _, tab = base
    p = R.study_point('bypass', 1, 1, quick=True)
    print(f'\nDC transimpedance readout: feedthrough {p["feedthrough_rms_V"]:.3f} V rms vs motion {p["motion_rms_V"]:.3f} V '
          f'rms; lumped residual {p["ident"]["lumped_fit_rms"]:.3f} V')
    for name in ('EKF', 'UKF'):
        b, a = p[name], tab[name]
        print(f'{name}: theta {b["theta_rmse_deg"]:.3f} deg, amplitude {b["amplitude_rmse_deg"]:.3f} deg, phase '
              f'{b["phase_rmse_deg"]:.2f} deg ({b["n_phase"]} periods) vs AMDM {a["theta_rmse_deg"]:.4f} / '
              f'{a["amplitude_rmse_deg"]:.4f} / {a["phase_rmse_deg"]:.4f} deg')
        print(f'{name}: bypass / AMDM = theta {b["theta_rmse_rad"] / a["theta_rmse_rad"]:.2f}, amplitude '
              f'{b["amplitude_rmse_deg"] / a["amplitude_rmse_deg"]:.2f}, phase {b["phase_rmse_deg"] / a["phase_rmse_deg"]:.2f}')
        # measured (quick): 1.2x, 2.1x, 1.5x (1.3x, 2.7x, 2.3x before the drive amplifier, whose
        # 1 MHz lag both readouts share: it raised the AMDM's phase error 0.28 -> 0.34 deg) — it
        # degrades, it does not fail: in the locked steady state the feedthrough is a periodic
        # function of the drive phase, which the lumped fit partly absorbs (case_c.report)
        assert b['phase_rmse_deg'] > 1.3 * a['phase_rmse_deg'] and b['amplitude_rmse_deg'] > 1.5 * a['amplitude_rmse_deg']
    assert p['feedthrough_rms_V'] > 5 * p['motion_rms_V']
    assert p['ident']['lumped_fit_rms'] > 2 * R.identification(1, True)['lumped_fit_rms']


def test_sensitivity_to_sampling_rate_and_carrier(base):
    _, _, tab = base
    rows = {}
    for fs in (1e6, 2e6, 5e6, 10e6):
        rows[fs] = R.study_point('sampling', fs, 1, quick=True)
    print()
    for fs, p in rows.items():
        for sx, label in (('', 'explicit Euler'), ('_semi', 'semi-implicit')):
            e, u = p['EKF' + sx], p['UKF' + sx]
            print(f'{fs / 1e6:4.0f} MHz {label:>14}: EKF phase {e["phase_rmse_deg"]:.4f} deg, UKF {u["phase_rmse_deg"]:.4f} deg, '
                  f'amplitude {u["amplitude_rmse_deg"]:.4f} deg, theta {u["theta_rmse_rad"]:.2e} rad '
                  f'(Q_theta {p["ident" + sx]["Q_theta"]:.2e}){" " + u["failed"][:60] if u.get("failed") else ""}')
    # semi-implicit Euler runs at every rate without the explicit step's spurious growth: its phase
    # error hardly depends on the rate (measured 0.14-0.39 deg quick, 0.23-0.55 deg in the report)
    # and its angle error stays below the explicit filter's at the low rates
    for fs in (1e6, 2e6, 5e6, 10e6):
        assert not rows[fs]['UKF_semi'].get('failed')
        assert rows[fs]['UKF_semi']['phase_rmse_deg'] < 1.0
    for fs in (1e6, 2e6):
        assert rows[fs]['UKF_semi']['theta_rmse_rad'] < rows[fs]['UKF']['theta_rmse_rad']
    # explicit Euler (Eq. 82): it diverges or degrades at 1 MHz
    assert rows[1e6]['UKF'].get('failed') or rows[1e6]['UKF']['phase_rmse_deg'] > rows[10e6]['UKF']['phase_rmse_deg']
    # the 10 MHz replay is the coupled run itself (no feedback in the chain): the same numbers
    assert rows[10e6]['UKF']['phase_rmse_deg'] == pytest.approx(tab['UKF']['phase_rmse_deg'], rel=1e-12)
    c3 = R.study_point('carrier', 3.0, 1, quick=True)
    print(f'carrier 3 V: EKF phase {c3["EKF"]["phase_rmse_deg"]:.4f} deg, UKF {c3["UKF"]["phase_rmse_deg"]:.4f} deg, '
          f'a_cir {c3["ident"]["a_cir"] * 1e-12:.4f} V/pF, R {c3["ident"]["R"]:.3e}; 6 V: UKF {tab["UKF"]["phase_rmse_deg"]:.4f} deg')
    for name in ('EKF', 'UKF'):
        assert c3[name]['n_phase'] >= 30 and c3[name]['phase_rmse_deg'] < 3.0
    # the chain's gain falls with the carrier (square-law detector): a_cir at 3 V below that at 6 V
    assert abs(c3['ident']['a_cir']) < abs(R.identification(1, True)['a_cir'])


def test_ukf_converges_faster_from_a_poor_start():
    """Where the two filters differ: while sigma_theta is comparable to theta0. Started at 10 % of
    the reference state with a prior covering the error, the UKF's angle error over the
    convergence window (the first CONVERGE s) is measured 36 % (quick) / 38 % (report) below the
    EKF's; asserted: below 0.8x. At a 50 % start they agree within a few %. Both converge to the
    table's figures."""
    p = R.study_point('prior', 0.1, 1, quick=True)
    h = R.study_point('prior', 0.5, 1, quick=True)
    for name in ('EKF', 'UKF'):
        a, b = p[name], p[name + '_after']
        print(f'\n{name} from 10 % of the start state: first {R.CONVERGE * 1e3:.1f} ms theta RMSE {a["theta_rmse_rad"]:.3e} rad '
              f'(from 50 %: {h[name]["theta_rmse_rad"]:.3e}), phase {a["phase_rmse_deg"]:.4f} deg, amplitude '
              f'{a["amplitude_rmse_deg"]:.4f} deg; then {b["theta_rmse_rad"]:.3e} rad, phase {b["phase_rmse_deg"]:.4f} deg')
        assert b['theta_rmse_rad'] < 2e-3 and b['phase_rmse_deg'] < 2.0
    print(f'UKF/EKF over the convergence window: theta {p["UKF"]["theta_rmse_rad"] / p["EKF"]["theta_rmse_rad"]:.3f} '
          f'(from 50 %: {h["UKF"]["theta_rmse_rad"] / h["EKF"]["theta_rmse_rad"]:.3f})')
    assert p['UKF']['theta_rmse_rad'] < 0.8 * p['EKF']['theta_rmse_rad']
    assert abs(h['UKF']['theta_rmse_rad'] / h['EKF']['theta_rmse_rad'] - 1) < 0.1
