"""DriveSource through fmpy against independent references: the sine is the Python masters'
drive bit for bit (case_a.cosim.sine_drive); the schedule's phase is the integral of its
piecewise-linear frequency (here by the trapezoid rule on a fine grid, exact for a linear f, to
rounding); the cut-off holds v_after with du = 0; the amplifier noise is white, seeded, of the
stated sigma, and leaves du alone; a malformed schedule is refused at initialisation."""
import math

import numpy as np
import pytest
from fmpy.fmi1 import FMICallException

from memscosim import FMU_DIR
from memscosim.case_a.cosim import sine_drive
from memscosim.slave import Slave

FMU = f"{FMU_DIR}/DriveSource.fmu"


def _run(n, h, **params):
    s = Slave(FMU, **params)
    rows = [s.get("u", "du", "f")]
    for _ in range(n):
        s.step(h)
        rows.append(s.get("u", "du", "f"))
    s.close()
    return np.array(rows)


def test_sine_is_the_python_masters_drive_bit_for_bit():
    h, n = 1.6e-6, 2000
    y = _run(n, h, waveform=1, amplitude=1.2, frequency=1700.0, phase=0.3, offset=0.1)
    u = sine_drive(1.2, 1700.0, phase=0.3, offset=0.1)
    want = np.array([u(k * h) for k in range(n + 1)])
    assert y[:, :2].tobytes() == want.tobytes()
    assert np.all(y[:, 2] == 1700.0)


def test_schedule_phase_is_the_integral_of_its_frequency():
    knots = [(0.0, 1600.0), (0.01, 1258.0), (0.015, 1300.0)]
    sched = ",".join(f"{t!r}:{f!r}" for t, f in knots)
    h, n = 2e-6, 10000
    y = _run(n, h, waveform=2, amplitude=30.0, offset=30.0, schedule=sched)
    t = np.arange(n + 1) * h
    f = np.interp(t, [k[0] for k in knots], [k[1] for k in knots])
    assert np.max(np.abs(y[:, 2] - f)) < 1e-9 * 1600
    phase = np.concatenate([[0.0], np.cumsum(0.5 * (f[1:] + f[:-1]) * h)]) * 2 * math.pi
    # the trapezoid rule is exact for piecewise-linear f up to the knot inside a step (O(h^2 f'))
    # and rounding over 10^4 steps
    u = 30.0 + 30.0 * np.sin(phase)
    assert np.max(np.abs(y[:, 0] - u)) < 30.0 * 2e-7
    assert np.max(np.abs(y[:, 1] - 30.0 * 2 * math.pi * f * np.cos(phase))) < 30.0 * 2 * math.pi * 1600 * 2e-7


def test_cut_off_holds_v_after():
    h = 1e-5
    y = _run(300, h, waveform=1, amplitude=2.0, frequency=500.0, t_cut=1e-3, v_after=0.25)
    t = np.arange(301) * h
    after = t >= 1e-3
    assert np.all(y[after, 0] == 0.25) and np.all(y[after, 1] == 0.0)
    assert np.any(y[~after, 0] != 0.25)


def test_amplifier_noise_is_seeded_white_and_of_its_sigma():
    h, n = 1e-5, 20000
    base = _run(n, h, waveform=1, amplitude=0.0, offset=1.0)
    a = _run(n, h, waveform=1, amplitude=0.0, offset=1.0, noise_sigma=0.01, seed=5)
    b = _run(n, h, waveform=1, amplitude=0.0, offset=1.0, noise_sigma=0.01, seed=5)
    c = _run(n, h, waveform=1, amplitude=0.0, offset=1.0, noise_sigma=0.01, seed=6)
    assert a.tobytes() == b.tobytes() and a.tobytes() != c.tobytes()
    e = a[:, 0] - base[:, 0]
    assert abs(np.std(e) / 0.01 - 1) < 0.03 and abs(np.mean(e)) < 4 * 0.01 / math.sqrt(n)
    assert abs(np.corrcoef(e[1:], e[:-1])[0, 1]) < 0.03  # white: no lag-1 correlation
    assert np.all(a[:, 1] == base[:, 1])  # du is the commanded slope


@pytest.mark.parametrize("sched", ["0:100,0:200", "1:100", "0:100,x:3", "0:-5", ""])
def test_a_malformed_schedule_is_refused_at_initialisation(sched):
    with pytest.raises(FMICallException):
        Slave(FMU, waveform=2, schedule=sched)
