"""Recorded experiments on disk: the data format of `./run record` and `./run identify --data`
(issue 16), the one a laboratory exports from its DAQ.

A record folder holds one CSV per experiment and a `manifest.json`:

- `<experiment>.csv`: a header row of `name [unit]` cells (the first column is `t [s]`, the
  sample instants, strictly increasing at the manifest's sample rate), then one row per sample,
  numbers written with 17 significant digits (they read back bit for bit);
- `manifest.json`: `{"format": "memscosim-records", "version": 1, "case": ..., "experiments":
  [{"name", "file", "sample_rate" [Hz], "temperature" [degC], "instrument": {...},
  "settings": {...}, "columns": {name: unit}}], "meta": {...}}`.

`read` checks a folder against what an identification needs (`Need`: the experiments, their
columns with units, the shortest duration) and raises `RecordError` naming the file, the column
or the setting of the first problem: a missing or misnamed column, a wrong unit, time that does
not increase, a NaN or empty cell, a record too short for its experiment, a sample rate that
differs from the manifest's. `write` writes a folder whole or not at all (into a temporary folder
beside the target, renamed at the end).
"""
import json
import math
import os
import re
import shutil
import tempfile
from dataclasses import dataclass, field

import numpy as np

FORMAT, VERSION = 'memscosim-records', 1
MANIFEST = 'manifest.json'
_HEADER = re.compile(r'^\s*([A-Za-z_][A-Za-z0-9_.]*)\s*\[([^\[\]]*)\]\s*$')
#: the sample rate of a file must match the manifest's within this (relative): a DAQ clock is
#: exact to far better, a resampled or decimated file is off by a factor
RATE_TOLERANCE = 1e-6


class RecordError(ValueError):
    """A record folder that cannot be used; the message names the file, column or setting."""


@dataclass
class Experiment:
    """One experiment's record: the columns besides time (name -> unit), the samples (N x (1 +
    columns), time first) and what the laboratory notes beside them."""
    name: str
    columns: dict
    data: np.ndarray
    sample_rate: float
    temperature: float = 25.0
    instrument: dict = field(default_factory=dict)
    settings: dict = field(default_factory=dict)
    #: the CSV it was read from (read); written as '<name>.csv'
    file: str = ''

    def column(self, name):
        """The samples of column `name` (or 't')."""
        if name == 't':
            return self.data[:, 0]
        return self.data[:, 1 + list(self.columns).index(name)]

    @property
    def duration(self):
        return float(self.data[-1, 0] - self.data[0, 0]) if len(self.data) > 1 else 0.0


@dataclass
class Need:
    """What an identification step needs of one experiment: its columns (name -> unit) and the
    shortest record [s]."""
    columns: dict
    min_duration: float = 0.0


def _fmt(x):
    return repr(float(x)) if math.isfinite(x) else 'nan'


def write(folder, case, experiments, meta=None):
    """Writes `experiments` (a list of Experiment) as a record folder; all or nothing. Refuses
    (RecordError) data that `read` would refuse, so a written folder always reads back."""
    for e in experiments:
        _check_experiment(e, f'{e.name}.csv')
    parent = os.path.dirname(os.path.abspath(folder)) or '.'
    os.makedirs(parent, exist_ok=True)
    tmp = tempfile.mkdtemp(prefix='.records-', dir=parent)
    try:
        entries = []
        for e in experiments:
            fname = f'{e.name}.csv'
            with open(os.path.join(tmp, fname), 'w') as fh:
                fh.write(','.join(['t [s]'] + [f'{n} [{u}]' for n, u in e.columns.items()]) + '\n')
                for row in e.data:
                    fh.write(','.join(_fmt(x) for x in row) + '\n')
            entries.append(dict(name=e.name, file=fname, sample_rate=float(e.sample_rate), temperature=float(e.temperature),
                                instrument=e.instrument, settings=e.settings, columns=dict(e.columns)))
        with open(os.path.join(tmp, MANIFEST), 'w') as fh:
            json.dump(dict(format=FORMAT, version=VERSION, case=case, experiments=entries, meta=meta or {}), fh, indent=1)
        if os.path.exists(folder):
            shutil.rmtree(folder)
        os.replace(tmp, folder)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise


def _check_experiment(e, fname):
    d = np.asarray(e.data, float)
    if d.ndim != 2 or d.shape[1] != 1 + len(e.columns):
        raise RecordError(f'{fname}: {d.shape} samples for t and {len(e.columns)} columns')
    if not (math.isfinite(e.sample_rate) and e.sample_rate > 0):
        raise RecordError(f'{fname}: sample_rate = {e.sample_rate!r} Hz must be positive')
    check_samples(fname, ['t'] + list(e.columns), d, e.sample_rate)


def check_samples(fname, names, d, rate, said='the manifest says sample_rate ='):
    """RecordError naming the row and column of the first bad sample of d (time first) at `rate`."""
    bad = ~np.isfinite(d)
    if bad.any():
        r, c = np.argwhere(bad)[0]
        raise RecordError(f'{fname}: row {r + 1} (t = {float(d[r, 0])!r} s) column {names[c]!r}: {float(d[r, c])!r} is not a number')
    if len(d) < 2:
        raise RecordError(f'{fname}: {len(d)} sample(s): a record needs at least 2')
    dt = np.diff(d[:, 0])
    if (dt <= 0).any():
        r = int(np.argmax(dt <= 0)) + 1
        raise RecordError(f'{fname}: time does not increase at row {r + 1}: t = {float(d[r, 0])!r} s after {float(d[r - 1, 0])!r} s')
    got = (len(d) - 1) / (d[-1, 0] - d[0, 0])
    if abs(got / rate - 1) > RATE_TOLERANCE:
        raise RecordError(f'{fname}: its samples are at {got:.9g} Hz, {said} {rate:.9g} Hz')
    steps = dt * rate
    if np.max(np.abs(steps - 1)) > 1e-3:
        r = int(np.argmax(np.abs(steps - 1))) + 1
        raise RecordError(f'{fname}: uneven sampling at row {r + 1}: a step of {float(dt[r - 1])!r} s at {rate:.9g} Hz')


def read_csv(path, fname):
    """The header's (name, unit) cells and the samples of a record CSV; RecordError if malformed."""
    with open(path) as fh:
        header = fh.readline()
        if not header.strip():
            raise RecordError(f'{fname}: empty file (no header row)')
        cells = [c for c in header.rstrip('\n').split(',')]
        cols = []
        for i, c in enumerate(cells):
            m = _HEADER.match(c)
            if not m:
                raise RecordError(f'{fname}: header cell {i + 1} {c.strip()!r} is not "name [unit]"')
            cols.append((m.group(1), m.group(2).strip()))
        rows = []
        for k, line in enumerate(fh, start=2):
            if not line.strip():
                continue
            parts = line.rstrip('\n').split(',')
            if len(parts) != len(cols):
                raise RecordError(f'{fname}: row {k - 1} has {len(parts)} cells, the header {len(cols)}')
            try:
                rows.append([float(p) if p.strip() else math.nan for p in parts])
            except ValueError as e:
                raise RecordError(f'{fname}: row {k - 1}: {e}') from None
    return cols, np.array(rows, float).reshape(-1, len(cols))


def read(folder, needs=None):
    """The experiments of a record folder as {name: Experiment}, checked against `needs`
    ({experiment name: Need}; None checks the format only). Raises RecordError."""
    mpath = os.path.join(folder, MANIFEST)
    if not os.path.isfile(mpath):
        raise RecordError(f'{mpath}: no manifest (a record folder holds manifest.json and one CSV per experiment)')
    try:
        man = json.load(open(mpath))
    except (json.JSONDecodeError, UnicodeDecodeError) as e:
        raise RecordError(f'{mpath}: not JSON: {e}') from None
    if not isinstance(man, dict) or man.get('format') != FORMAT or man.get('version') != VERSION:
        raise RecordError(f'{mpath}: format {man.get("format") if isinstance(man, dict) else None!r} version '
                          f'{man.get("version") if isinstance(man, dict) else None!r}; expected {FORMAT!r} {VERSION}')
    out = {}
    for i, ent in enumerate(man.get('experiments', [])):
        where = f'{mpath}: experiments[{i}]'
        for key in ('name', 'file', 'sample_rate', 'columns'):
            if key not in ent:
                raise RecordError(f'{where}: no {key!r}')
        name, fname = str(ent['name']), str(ent['file'])
        if os.path.basename(fname) != fname or not fname.endswith('.csv'):
            raise RecordError(f'{where}: file {fname!r} must be a .csv in the folder')
        rate = ent['sample_rate']
        if not (isinstance(rate, (int, float)) and math.isfinite(rate) and rate > 0):
            raise RecordError(f'{where} ({name}): sample_rate = {rate!r} Hz must be a positive number')
        path = os.path.join(folder, fname)
        if not os.path.isfile(path):
            raise RecordError(f'{path}: missing (listed in the manifest as experiment {name!r})')
        cols, data = read_csv(path, fname)
        if cols[0] != ('t', 's'):
            raise RecordError(f'{fname}: the first column is {cols[0][0]!r} [{cols[0][1]}]; it must be t [s]')
        listed = dict(ent['columns'])
        in_file = dict(cols[1:])
        if listed != in_file:
            raise RecordError(f'{fname}: its columns {in_file} differ from the manifest\'s {listed}')
        check_samples(fname, [c for c, _ in cols], data, float(rate))
        out[name] = Experiment(name=name, columns=in_file, data=data, sample_rate=float(rate),
                               temperature=float(ent.get('temperature', 25.0)), instrument=ent.get('instrument', {}),
                               settings=ent.get('settings', {}), file=fname)
    check_needs(folder, out, needs)
    return out


def check_needs(folder, out, needs):
    """RecordError naming the file and column of the first experiment of `out` (read from
    `folder`) that does not hold what `needs` ({name: Need}) asks for."""
    mpath = os.path.join(folder, MANIFEST)
    for name, need in (needs or {}).items():
        if name not in out:
            raise RecordError(f'{mpath}: no experiment {name!r} (the folder has {sorted(out)})')
        e = out[name]
        fname = e.file or f'{name}.csv'
        for col, unit in need.columns.items():
            if col not in e.columns:
                raise RecordError(f'{fname}: no column {col!r} [{unit}] (it has {", ".join(f"{c} [{u}]" for c, u in e.columns.items())})')
            if e.columns[col] != unit:
                raise RecordError(f'{fname}: column {col!r} is in [{e.columns[col]}], expected [{unit}]')
        if e.duration < need.min_duration:
            raise RecordError(f'{fname}: {e.duration:.6g} s recorded, the experiment {name!r} needs at least '
                              f'{need.min_duration:.6g} s')
