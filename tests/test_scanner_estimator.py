"""ScannerEstimator through fmpy (SPEC §3.6): the interface, bad input refused with the variable's
name, steps checked against Ts, the estimate of a steady motion read through the lumped model,
the reference scored by the same period code, the sign mirror, and FMU-state round trips. Small
synthetic records (a few ms at 10 MHz, seconds of wall time); the coupled case C runs are
tests/test_case_c.py."""
import math

import numpy as np
import pytest
from fmpy.fmi1 import FMICallException

from memscosim import fmu_path
from memscosim.slave import Slave

TS = 1e-7
F_DR, A, PSI = 31.12e3, 0.04, 0.4
P = dict(C0=5.71e-12, theta0=0.2, Cb=9.79e-12, a_cir=-0.3574e12, b_cir=6.3945)


def motion(t, sign=1.0):
    w = math.pi * F_DR
    return sign * A * math.sin(w * t + PSI), sign * A * w * math.cos(w * t + PSI)


def y_of(th):
    return P['a_cir'] * (P['C0'] * math.exp(-(th / P['theta0']) ** 2) + P['Cb']) + P['b_cir']


def run(n, rng=None, delay=0.0, **params):
    p = dict(Q_theta=1e14, delay=delay, score_reference=True, theta_init=motion(0)[0], omega_init=motion(0)[1])
    p.update(params)
    out = np.empty((n, 4))
    with Slave(fmu_path('ScannerEstimator'), 'se', **p) as s:
        vin = [s.vr[k] for k in ('v_drive', 'y_cap', 'theta_ref')]
        vout = [s.vr[k] for k in ('theta', 'amplitude_deg', 'phase_deg', 'ref_phase_deg')]
        vcnt = [s.vr['period_count'], s.vr['ref_period_count']]
        for k in range(n):
            t = k * TS
            th = motion(t - delay)[0]
            y = y_of(th) + (rng.normal(0.0, math.sqrt(1.92e-4)) if rng is not None else 0.0)
            v = 30 + 30 * math.sin(2 * math.pi * F_DR * t)
            s.fmu.setReal(vin, [v, y, motion(t)[0]])
            s.fmu.doStep(currentCommunicationPoint=t, communicationStepSize=TS)
            out[k] = s.fmu.getReal(vout)
        counts = s.fmu.getInteger(vcnt)
    return out, counts


@pytest.mark.parametrize('filt', [1, 2])
def test_tracks_a_steady_motion_with_delay_and_scores_the_reference(filt):
    rng = np.random.default_rng(5)
    n = 30_000
    out, counts = run(n, rng, delay=17.58e-6, filter=filt)
    truth = np.array([motion((k + 1) * TS)[0] for k in range(n)])
    rmse = float(np.sqrt(np.mean((out[n // 2:, 0] - truth[n // 2:]) ** 2)))
    print(f'\nfilter {filt}: present theta RMSE {rmse:.2e} rad, last period amplitude {out[-1, 1]:.4f} deg '
          f'(truth {math.degrees(A):.4f}), phase {out[-1, 2]:.3f} deg vs reference {out[-1, 3]:.3f} deg; periods {counts}')
    assert rmse < 0.03 * A
    assert counts[0] > 10 and abs(counts[0] - counts[1]) <= 4
    assert abs(out[-1, 1] - math.degrees(A)) < 0.05
    assert abs(out[-1, 2] - out[-1, 3]) < 2.0


def test_the_mirror_start_gives_the_mirror_estimate():
    a, _ = run(3000, filter=1)
    b, _ = run(3000, filter=1, theta_init=-motion(0)[0], omega_init=-motion(0)[1])
    assert np.array_equal(a[:, 0], -b[:, 0])


def test_bad_parameters_and_steps_are_refused():
    """fmi2Error for a bad filter code and a zero Gaussian width (the messages naming the variable
    are checked in the Rust unit tests, fmus/scanner_estimator.rs), and for a step that is not a
    multiple of Ts; the instance goes on working after the refused step."""
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave
    path = fmu_path('ScannerEstimator')
    md = read_model_description(path)
    d = extract(path)
    vr = {v.name: v.valueReference for v in md.modelVariables}
    for name, setter, value in (('filter', 'setInteger', 3), ('theta0', 'setReal', 0.0), ('ukf_kappa', 'setReal', -2.0)):
        f = FMU2Slave(guid=md.guid, unzipDirectory=d, modelIdentifier='ScannerEstimator', instanceName='bad')
        f.instantiate()
        f.setupExperiment(startTime=0.0)
        refused = False
        try:
            getattr(f, setter)([vr[name]], [value])
            f.enterInitializationMode()
            f.exitInitializationMode()
        except FMICallException:
            refused = True
        f.freeInstance()
        assert refused, name
    # a step that is not a multiple of Ts
    with Slave(path, 'steps', Q_theta=1e14) as s:
        with pytest.raises(FMICallException):
            s.fmu.doStep(currentCommunicationPoint=0.0, communicationStepSize=1.5e-7)
        s.fmu.doStep(currentCommunicationPoint=0.0, communicationStepSize=3e-7)
        th = s.get('theta')[0]
        assert math.isfinite(th)


def test_fmu_state_round_trip_continues_identically():
    path = fmu_path('ScannerEstimator')

    def steps(s, k0, k1):
        out = []
        for k in range(k0, k1):
            t = k * TS
            s.set(v_drive=30 + 30 * math.sin(2 * math.pi * F_DR * t), y_cap=y_of(motion(t)[0]), theta_ref=motion(t)[0])
            s.fmu.doStep(currentCommunicationPoint=t, communicationStepSize=TS)
            out.append(s.get('theta', 'P_theta', 'phase_deg'))
        return out
    with Slave(path, 'a', Q_theta=1e14, delay=3.3e-6, theta_init=motion(0)[0], omega_init=motion(0)[1]) as a:
        steps(a, 0, 2000)
        st = a.fmu.getFMUstate()
        blob = a.fmu.serializeFMUstate(st)
        a.fmu.freeFMUstate(st)
        ref = steps(a, 2000, 4000)
    with Slave(path, 'b', start_time=0.0, Q_theta=1e14, delay=3.3e-6, theta_init=motion(0)[0], omega_init=motion(0)[1]) as b:
        st = b.fmu.deSerializeFMUstate(blob)
        b.fmu.setFMUstate(st)
        b.fmu.freeFMUstate(st)
        got = steps(b, 2000, 4000)
    assert got == ref
