"""Case C's identification experiments as a record folder (`memscosim.records`), and back:
`./run record c` writes the ring-down, the zero-motion noise record and the training sweep that
`./run identify c --plant` runs, `./run identify c --data DIR` identifies from them with the same
steps (`case_c.ident.identify`): the same records give the same parameters bit for bit.

The DAQ samples at 10 MHz (the estimator's sample period, 1e-7 s); the reference is the PSD angle
`theta_psd` [rad] (its own delay and bias, identified); sample k at t_k.

| experiment | file | columns | settings |
|---|---|---|---|
| ring-down under the DC bias (carrier off) | `ringdown.csv` | v_o1 [V] (the TIA output), theta_psd [rad] | c_meter [F] (the capacitance meter at rest), v_bias [V] |
| zero motion, carrier on | `noise.csv` | y_cap [V] | — |
| training sweep | `train.csv` | v_drive [V], y_cap [V], theta_psd [rad] | schedule_scale |
"""
import math

import numpy as np

from .. import records
from ..records import Experiment, Need, RecordError
from . import cosim as C

DAQ = dict(kind='DAQ', sample_rate_Hz=1.0 / C.TS, channels='AMDM circuit outputs, drive voltage, PSD reference (rad)')
NEEDS = {'ringdown': Need({'v_o1': 'V', 'theta_psd': 'rad'}, 2e-3), 'noise': Need({'y_cap': 'V'}, 0.2e-3),
         'train': Need({'v_drive': 'V', 'y_cap': 'V', 'theta_psd': 'rad'}, 1e-3)}


def to_records(ex):
    rd, ny, tr = ex['rd'], ex['ny'], ex['train']
    mk = lambda name, cols, arrs, settings=None: Experiment(  # noqa: E731
        name=name, columns=cols, data=np.column_stack(arrs), sample_rate=1.0 / C.TS, instrument=DAQ,
        settings=settings or {})
    return [mk('ringdown', {'v_o1': 'V', 'theta_psd': 'rad'}, [rd['t'], rd['v_o1_daq'], rd['theta_psd']],
               dict(c_meter=float(rd['c_meter']), v_bias=float(C.V_BIAS_RINGDOWN))),
            mk('noise', {'y_cap': 'V'}, [np.arange(len(ny)) * C.TS, ny]),
            mk('train', {'v_drive': 'V', 'y_cap': 'V', 'theta_psd': 'rad'}, [tr['t'], tr['v'], tr['y'], tr['theta_psd']],
               dict(schedule_scale=ex.get('schedule_scale')))]


def write(folder, ex, meta=None):
    records.write(folder, 'c', to_records(ex), meta=meta)


def from_records(folder):
    got = records.read(folder, NEEDS)
    for n in NEEDS:
        if abs(got[n].sample_rate * C.TS - 1) > records.RATE_TOLERANCE:
            raise RecordError(f'{n}.csv: sample_rate = {got[n].sample_rate:.9g} Hz; case C identifies and estimates '
                              f'at 1/Ts = {1 / C.TS:.9g} Hz')
    r = got['ringdown']
    c_meter = r.settings.get('c_meter')
    if not (isinstance(c_meter, (int, float)) and math.isfinite(c_meter) and c_meter > 0):
        raise RecordError(f'ringdown.csv: setting c_meter = {c_meter!r} F (the capacitance meter at rest) must be a '
                          'positive number')
    rd = dict(t=r.column('t'), v_o1_daq=r.column('v_o1'), theta_psd=r.column('theta_psd'), c_meter=float(c_meter))
    tr = got['train']
    train = dict(t=tr.column('t'), v=tr.column('v_drive'), y=tr.column('y_cap'), theta_psd=tr.column('theta_psd'))
    return dict(rd=rd, ny=got['noise'].column('y_cap'), train=train, schedule_scale=tr.settings.get('schedule_scale'))
