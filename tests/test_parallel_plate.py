"""ParallelPlateSensor through fmpy: Table 3.4 (off-axis rejection, SPEC §4.5) and the
sensor's physics as seen from outside the FMU (bias on/off, feedthrough, temperature, noise).

Table 3.4 is computed as the dissertation did (Eq. 56-57): the same motion through the single-axis
model (axes=1, off-axis ignored) and the dual-axis model (axes=2), main axis +-3 mrad at 1700 Hz,
off-axis ratio 1/10/50 % at phase phi; R_off = 1 - (E_y/RMS(y_single)) / ratio.
"""
import csv
import math
import os

import numpy as np
import pytest

from memscosim import RESULTS, fmu_path
from memscosim.case_a.offaxis import CHANNELS, TABLE_3_4, table_3_4
from memscosim.slave import Slave

CH = CHANNELS
EPS0 = 8.8541878128e-12


class Sensor(Slave):
    def __init__(self, _unzipdir, _md, name, **params):
        super().__init__(fmu_path('ParallelPlateSensor'), name, **params)


@pytest.fixture(scope='module')
def fmu():
    return None, None


DISSERTATION = TABLE_3_4


def test_table_3_4_off_axis_rejection():
    rows = [(phi, ratio, r) for phi, ratio, _, r in table_3_4()]
    os.makedirs(RESULTS, exist_ok=True)
    with open(os.path.join(RESULTS, 'table_3_4.csv'), 'w', newline='') as fh:
        w = csv.writer(fh)
        w.writerow(['phase_rad', 'off_ratio', 'dissertation_pct'] + [f'R_off_{c}_pct' for c in CH])
        for phi, ratio, r in rows:
            w.writerow([f'{phi:.6f}', ratio, DISSERTATION[ratio]] + [f'{x:.4f}' for x in r])
    print('\nTable 3.4 through the ParallelPlateSensor FMU (fmpy), R_off in %:')
    print(f'{"phase":>6} {"ratio":>6} {"diss.":>7} ' + ' '.join(f'{c:>8}' for c in CH))
    for phi, ratio, r in rows:
        print(f'{phi:6.3f} {ratio:6.2f} {DISSERTATION[ratio]:7.2f} ' + ' '.join(f'{x:8.4f}' for x in r))
    for phi, ratio, r in rows:
        # the mirror-symmetric layout: 2A rejects exactly like 1A, 2B like 1B
        assert abs(r[0] - r[2]) < 1e-6 and abs(r[1] - r[3]) < 1e-6
        if ratio >= 0.10:
            for i in (0, 2):  # outer channels against the dissertation
                assert abs(r[i] - DISSERTATION[ratio]) <= 0.03, (phi, ratio, CH[i], r[i])
        for i in (1, 3):  # inner channels reject less (SPEC 4.5), but still > 99.8 %
            assert 99.8 < r[i] < r[0] + 1e-9, (phi, ratio, CH[i], r[i])


def test_zero_angle_capacitance_is_parallel_plate(fmu):
    unzipdir, md = fmu
    s = Sensor(unzipdir, md, 'c0')
    c = s.get('C_1A', 'C_1B', 'C_2A', 'C_2B')
    s.close()
    W, SA, SB, DW, Dn = 2780e-6, 400e-6, 320e-6, 195e-6, 19.2e-6
    assert c[0] == pytest.approx(EPS0 * SA * SA / Dn, rel=1e-12)
    assert c[1] == pytest.approx(EPS0 * SB * SA / Dn, rel=1e-12)
    assert c[2] == pytest.approx(c[0], rel=1e-15) and c[3] == pytest.approx(c[1], rel=1e-15)


def test_bias_off_leaves_only_feedthrough(fmu):
    unzipdir, md = fmu
    s = Sensor(unzipdir, md, 'bias', k_ft=2e-7)
    s.set(theta_y=1e-3, omega_y=10.0, du_drive=5000.0, bias_on=True)
    on = np.array(s.get('y_1A', 'y_2A'))
    s.set(bias_on=False)
    off = np.array(s.get('y_1A', 'y_2A'))
    s.close()
    assert off == pytest.approx([2e-7 * 5000.0] * 2, rel=1e-15)
    # motion signal = on - off: opposite sign on the two outer channels (mirror layout)
    motion = on - off
    assert motion[0] * motion[1] < 0 and abs(motion[0]) > 1e-4


def test_temperature_moves_the_gap(fmu):
    unzipdir, md = fmu
    s = Sensor(unzipdir, md, 'temp', dDn_dT=10e-9)
    c_cold = s.get('C_1A')[0]
    s.set(temperature=35.7)
    c_hot = s.get('C_1A')[0]
    s.close()
    d_cold, d_hot = 19.2e-6, 19.2e-6 + 10e-9 * (35.7 - 22.9)
    assert c_hot / c_cold == pytest.approx(d_cold / d_hot, rel=1e-12)


def test_noise_is_seeded_and_has_the_set_sigma(fmu):
    unzipdir, md = fmu

    def record(seed, n=4000):
        s = Sensor(unzipdir, md, f'n{seed}', noise_sigma=1e-3, seed=seed)
        out = []
        for _ in range(n):
            s.step(1e-6)
            out.append(s.get('y_1A', 'y_1B', 'y_2A', 'y_2B'))
        s.close()
        return np.array(out)

    a, b, c = record(5), record(5), record(6)
    assert np.array_equal(a, b)
    assert not np.array_equal(a, c)
    # 16000 samples: the standard error of the sample std is 0.56 %
    assert np.std(a) == pytest.approx(1e-3, rel=0.03)
    assert abs(np.mean(a)) < 5 * 1e-3 / math.sqrt(a.size)
    # channels are independent
    assert abs(np.corrcoef(a[:, 0], a[:, 1])[0, 1]) < 0.05


def test_inputs_that_close_the_gap_are_refused(fmu):
    from fmpy.fmi1 import FMICallException
    unzipdir, md = fmu
    s = Sensor(unzipdir, md, 'touch')
    s.set(theta_y=0.02)  # W/2 * 0.02 = 27.8 um > 19.2 um
    with pytest.raises(FMICallException):
        s.get('y_1A')
    s.set(theta_y=1e-3)  # the instance goes on working
    assert math.isfinite(s.get('y_1A')[0])
    s.close()
