"""Case B's identification experiments as a record folder (`memscosim.records`), and back:
`./run record b` writes the training power-cut trials and the zero-input record that
`./run identify b --plant` runs, `./run identify b --data DIR` identifies from them with the same
steps (`case_b.ident.identify`): the same records give the same parameters bit for bit.

The DAQ (NI PCIe-6251, 500 kHz: the estimator's sample period) records per trial the drive
voltage `v_drive` [V], the comb's sensing voltage `y_cap` [V] and the PSD reference `psd` [rad]
(its amplifier's output converted to an angle, with its own delay and offset, identified), sample
k at t_k; the power cut is at the manifest's `t_cut` [s], `n_pre` samples into the record.

| experiment | file | settings |
|---|---|---|
| zero input (plant at rest, bias on) | `zero_input.csv` (y_cap) | — |
| training trial i | `trial_<i>.csv` (v_drive, y_cap, psd) | trial, t_cut [s], n_pre, schedule_scale, hold_trim |
"""
import math

import numpy as np

from .. import records
from ..records import Experiment, Need, RecordError
from . import cosim as C

TRIAL_COLS = {'v_drive': 'V', 'y_cap': 'V', 'psd': 'rad'}
DAQ = dict(kind='DAQ', model='NI PCIe-6251 (simulated)', sample_rate_Hz=1.0 / C.TS,
           channels='v_drive (drive voltage), y_cap (comb sensing circuit), psd (PSD reference, rad)')
#: the shortest records the identification accepts: the zero-input noise over 5 ms, a trial over
#: the profile fit window after its cut
ZERO_MIN, TRIAL_MIN = 5e-3, 0.02


def to_records(ex):
    """The Experiment list of a case B experiments dict (train: run_trial records, y0)."""
    out = [Experiment(name='zero_input', columns={'y_cap': 'V'},
                      data=np.column_stack([np.arange(len(ex['y0'])) * C.TS, ex['y0']]), sample_rate=1.0 / C.TS,
                      instrument=DAQ)]
    for r in ex['train']:
        out.append(Experiment(name=f"trial_{r['trial']}", columns=dict(TRIAL_COLS),
                              data=np.column_stack([r['t'], r['v'], r['y'], r['psd']]), sample_rate=1.0 / C.TS,
                              instrument=DAQ,
                              settings=dict(trial=int(r['trial']), t_cut=float(r['t_cut']), n_pre=int(r['n_pre']),
                                            schedule_scale=ex.get('schedule_scale'), hold_trim=ex.get('hold_trim'))))
    return out


def write(folder, ex, meta=None):
    records.write(folder, 'b', to_records(ex), meta=meta)


def from_records(folder):
    """(experiments dict for the identification) from a record folder: train (the trials in the
    manifest's order, without truth: truth_theta NaN), y0, and the settings the drive used."""
    got = records.read(folder)
    needs = {'zero_input': Need({'y_cap': 'V'}, ZERO_MIN)}
    trials = [n for n in got if n.startswith('trial_')]
    if not trials:
        raise RecordError(f'{folder}: no trial_<i> experiment (case B identifies from its power-cut trials)')
    needs.update({n: Need(dict(TRIAL_COLS), TRIAL_MIN) for n in trials})
    records.check_needs(folder, got, needs)
    for n, e in got.items():
        if abs(e.sample_rate * C.TS - 1) > records.RATE_TOLERANCE:
            raise RecordError(f'{n}.csv: sample_rate = {e.sample_rate:.9g} Hz; case B identifies and estimates at '
                              f'1/Ts = {1 / C.TS:.9g} Hz')
    train = []
    scale = trim = None
    for n in trials:
        e = got[n]
        fname = f'{n}.csv'
        for key in ('t_cut', 'n_pre'):
            if key not in e.settings:
                raise RecordError(f'{fname}: the manifest gives no setting {key!r} (the power cut)')
        n_pre, t_cut = e.settings['n_pre'], e.settings['t_cut']
        if not (isinstance(n_pre, int) and 0 < n_pre < len(e.data) - 1):
            raise RecordError(f'{fname}: setting n_pre = {n_pre!r} must be a sample index inside the record')
        t = e.column('t')
        if not (isinstance(t_cut, (int, float)) and math.isfinite(t_cut) and abs(t[n_pre] - t_cut) <= 0.5 * C.TS):
            raise RecordError(f'{fname}: setting t_cut = {t_cut!r} s is not the time of sample n_pre = {n_pre} '
                              f'({t[n_pre]!r} s)')
        train.append(dict(t=t, t_cut=float(t_cut), n_pre=n_pre, v=e.column('v_drive'), y=e.column('y_cap'),
                          psd=e.column('psd'), truth_theta=np.full(len(t), np.nan),
                          trial=e.settings.get('trial', n[len('trial_'):])))
        scale = e.settings.get('schedule_scale', scale)
        trim = e.settings.get('hold_trim', trim)
    return dict(train=train, y0=got['zero_input'].column('y_cap'), schedule_scale=scale, hold_trim=trim)
