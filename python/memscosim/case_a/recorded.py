"""Case A's identification experiments as a record folder (`memscosim.records`), and back:
`./run record a` writes what `case_a.ident.experiments` ran, `./run identify a --data DIR` reads
it and runs `case_a.ident.identify_from` on it. The same records give the same parameters bit for
bit (the CSV numbers are written with 17 significant digits).

Two instruments, each with its own file and time base, as a laboratory records them:

- the DAQ (625 kHz, the estimator's sample period): the amplified driving voltage `u_drive` [V]
  (the PZT amplifier's output, which the dissertation's scope recorded beside the sensing
  signals; the estimator's input) and the four sensing channels `y_1A` … `y_2B` [V], sample k at
  t_k = k·Ts;
- the LDV (its velocity output on the scope, same clock): `ldv` [rad/s], sample k at t_{k+1}
  (the instant the plant's state after step k describes; the LDV's own 6.9 µs delay is in the
  signal and is identified, not corrected here).

| experiment | files | settings |
|---|---|---|
| zero input | `zero_input.csv` (y), `zero_input_ldv.csv` | — |
| ring-down | `ringdown.csv` (u_drive), `ringdown_ldv.csv` | amp [V], pulse [s], record [s] |
| bias on/off | `bias_on.csv` (u_drive, y), `bias_off.csv` (y), `bias_on_ldv.csv` | amp [V], freq [Hz] (whole periods per record), settle [s], record [s] |
| stepped sine | `sweep.csv` (u_drive), `sweep_ldv.csv` | freqs [Hz], amp [V], settle_first, settle, window [s] |
"""
import math

import numpy as np

from .. import records
from ..records import Experiment, Need, RecordError
from .cosim import CH, TS
from .ident import sweep_plan, sweep_segments

Y = {f'y_{c}': 'V' for c in CH}
U = {'u_drive': 'V'}
LDV_COL = {'ldv': 'rad/s'}
DAQ = dict(kind='DAQ', sample_rate_Hz=1.0 / TS, channels='u_drive, y_1A..y_2B (sensing circuit outputs)')
LDV = dict(kind='LDV', output='angular velocity of the main axis [rad/s]', delay='not corrected (identified)')
#: what the identification needs of each file
NEEDS = {
    'zero_input': Need(Y, 1e-3), 'zero_input_ldv': Need(LDV_COL, 1e-3),
    'ringdown': Need(U, 5e-3), 'ringdown_ldv': Need(LDV_COL, 5e-3),
    'bias_on': Need(dict(U, **Y), 0.1), 'bias_off': Need(Y, 0.1), 'bias_on_ldv': Need(LDV_COL, 0.1),
    'sweep': Need(U, 0.05), 'sweep_ldv': Need(LDV_COL, 0.05),
}
SETTINGS = {'ringdown': ('amp', 'pulse', 'record'), 'bias_on': ('amp', 'freq', 'settle', 'record'),
            'sweep': ('freqs', 'amp', 'settle_first', 'settle', 'window')}


def _exp(name, t, cols, values, temperature, instrument, settings=None):
    data = np.column_stack([np.asarray(t, float)] + [np.asarray(v, float) for v in values])
    return Experiment(name=name, columns=cols, data=data, sample_rate=1.0 / TS, temperature=float(temperature),
                      instrument=instrument, settings=settings or {})


def to_records(ex):
    """The Experiment list of a `case_a.ident.experiments` result."""
    T = ex['temperature']
    z, r, f, s = ex['zero'], ex['ring'], ex['ft'], ex['sweep']
    nz = len(z['ldv'])
    ys = lambda y: [y[:, j] for j in range(len(CH))]  # noqa: E731
    n_on = len(f['t_y'])
    rec = f['record_s'] if 'record_s' in f else n_on * TS
    ft_settings = dict(amp=f['amp'], freq=f['freq'], settle=f['settle'], record=rec)
    return [
        _exp('zero_input', np.arange(nz) * TS, Y, ys(z['y']), T, DAQ),
        _exp('zero_input_ldv', (np.arange(nz) + 1) * TS, LDV_COL, [z['ldv']], T, LDV),
        _exp('ringdown', np.arange(len(r['u'])) * TS, U, [r['u']], T, DAQ, r['settings']),
        _exp('ringdown_ldv', r['t_all'], LDV_COL, [r['ldv_all']], T, LDV, r['settings']),
        _exp('bias_on', f['t_y'], dict(U, **Y), [f['u']] + ys(f['y_on']), T, DAQ, dict(ft_settings, bias='on')),
        _exp('bias_off', f['t_y'] + n_on * TS, Y, ys(f['y_off']), T, DAQ, dict(ft_settings, bias='off')),
        _exp('bias_on_ldv', f['t_ldv'], LDV_COL, [f['ldv']], T, LDV, dict(ft_settings, bias='on')),
        _exp('sweep', np.arange(len(s['u'])) * TS, U, [s['u']], T, DAQ, s['settings']),
        _exp('sweep_ldv', s['t_ldv'], LDV_COL, [s['ldv']], T, LDV, s['settings']),
    ]


def write(folder, ex, meta=None):
    records.write(folder, 'a', to_records(ex), meta=meta)


def _setting(e, key, fname):
    if key not in e.settings:
        raise RecordError(f'{fname}: the manifest gives no setting {key!r} (it needs {SETTINGS[e.name]})')
    v = e.settings[key]
    ok = (isinstance(v, list) and v and all(isinstance(x, (int, float)) and math.isfinite(x) and x > 0 for x in v)
          if key == 'freqs' else isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) and v > 0)
    if not ok:
        raise RecordError(f'{fname}: setting {key} = {v!r} must be a positive number' + (' list' if key == 'freqs' else ''))
    return v


def from_records(folder):
    """The experiments dict `case_a.ident.identify_from` takes, read from a record folder."""
    got = records.read(folder, NEEDS)
    for name, e in got.items():
        if name in NEEDS and abs(e.sample_rate * TS - 1) > records.RATE_TOLERANCE:
            raise RecordError(f'{name}.csv: sample_rate = {e.sample_rate:.9g} Hz; the case A identification and its '
                              f'estimator run at 1/Ts = {1 / TS:.9g} Hz')
    temps = {e.temperature for n, e in got.items() if n in NEEDS}
    if len(temps) != 1:
        raise RecordError(f'{folder}: the experiments were recorded at different temperatures {sorted(temps)} degC; '
                          'one identification is for one temperature')
    T = temps.pop()
    col = lambda n, c: got[n].column(c)  # noqa: E731
    ymat = lambda n: np.column_stack([col(n, k) for k in Y])  # noqa: E731

    zero = dict(y=ymat('zero_input'), ldv=col('zero_input_ldv', 'ldv'))
    if len(zero['y']) != len(zero['ldv']):
        raise RecordError('zero_input_ldv.csv: its rows differ in number from zero_input.csv')

    rd = got['ringdown']
    pulse = _setting(rd, 'pulse', 'ringdown.csv')
    n_p = int(round(pulse / TS))
    t_all, ldv_all = col('ringdown_ldv', 't'), col('ringdown_ldv', 'ldv')
    if n_p >= len(t_all) - 2:
        raise RecordError(f'ringdown_ldv.csv: {len(t_all)} samples, the pulse (setting pulse = {pulse!r} s) takes {n_p}')
    ring = dict(t_ldv=t_all[n_p:], ldv=ldv_all[n_p:], u=col('ringdown', 'u_drive'), t_all=t_all, ldv_all=ldv_all,
                settings=dict(rd.settings))

    on, off = got['bias_on'], got['bias_off']
    amp = _setting(on, 'amp', 'bias_on.csv')
    freq = _setting(on, 'freq', 'bias_on.csv')
    n_on = len(on.data)
    if len(off.data) != n_on or len(got['bias_on_ldv'].data) != n_on:
        raise RecordError(f'bias_off.csv / bias_on_ldv.csv: {len(off.data)} / {len(got["bias_on_ldv"].data)} rows; '
                          f'the bias-off record must repeat the bias-on record ({n_on} rows)')
    periods = n_on * TS * freq
    if abs(periods - round(periods)) > 1e-6:
        raise RecordError(f'bias_on.csv: setting freq = {freq!r} Hz gives {periods:.6f} periods in its {n_on} samples; '
                          'the feedthrough cancellation needs whole periods (the bias-off record repeats the drive)')
    ft = dict(t_y=on.column('t'), u=on.column('u_drive'), y_on=ymat('bias_on'), y_off=ymat('bias_off'),
              t_ldv=col('bias_on_ldv', 't'), ldv=col('bias_on_ldv', 'ldv'), temperature=T, amp=amp, freq=freq,
              settle=on.settings.get('settle'))

    sw = got['sweep']
    st = {k: _setting(sw, k, 'sweep.csv') for k in SETTINGS['sweep']}
    segs, u_plan = sweep_plan(st['freqs'], st['amp'], st['settle_first'], st['settle'], st['window'])
    u = sw.column('u_drive')
    if len(u) != len(u_plan) or len(got['sweep_ldv'].data) != len(u_plan):
        raise RecordError(f'sweep.csv / sweep_ldv.csv: {len(u)} / {len(got["sweep_ldv"].data)} rows; its settings '
                          f'(freqs {st["freqs"]}, settle_first, settle, window) describe {len(u_plan)}')
    sweep = dict(sweep_segments(segs, col('sweep_ldv', 't'), col('sweep_ldv', 'ldv'), amp=st['amp']),
                 settings=dict(st), u=u)
    return dict(zero=zero, ring=ring, ft=ft, sweep=sweep, temperature=T)
