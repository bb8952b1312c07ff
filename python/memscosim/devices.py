"""Fabricated devices in the co-simulations (SPEC §3.9, issue 15).

Every plant and circuit FMU takes `device_seed` (0 = the nominal design). A case's whole pipeline
— its identification experiments, its test records, its calibration — runs on one device when
it runs inside `fabricated(seed)`:

    with fabricated(7):
        metrics = case_a.population.pipeline(quick=True)

`memscosim.slave.Slave` (through which every FMU instance of the Python pipelines is made) sets
`device_seed` on each FMU that declares it, unless the caller set it explicitly. Estimator FMUs do
not declare it: they never learn which device they run on. The tolerances each seed draws from
are `mems_core::device` (listed in mjcf/<device>/README.md).

The context is a `contextvars.ContextVar`, so a Dask worker running one device per task, or
threads, each see their own device; outside any `fabricated` block it is 0.

A device a user brings (`./run identify --plant FMU`, issue 16) is a plant FMU of their own with
our plant's interface: inside `bring(BroughtPlant(...))`, `memscosim.fmu_path` gives its path for
the plant it stands in for, `Slave` sets on it only the parameters it declares (the others are
noted in `brought().dropped`) plus the user's `--set` values, and `key()` (the caches' key)
tells it apart from every device of ours.
"""
import contextlib
import contextvars
import hashlib
from dataclasses import dataclass, field

_DEVICE = contextvars.ContextVar('device_seed', default=0)
_BROUGHT = contextvars.ContextVar('brought_plant', default=None)


@dataclass
class BroughtPlant:
    """A plant FMU a user brings in place of ours (`stands_for`: 'MicroScannerPlant' or
    'PiezoStagePlant'), with parameter values to set on it (`params`, by name)."""
    stands_for: str
    path: str
    params: dict = field(default_factory=dict)
    #: the parameters our pipelines set that this FMU does not declare (not set), by name
    dropped: set = field(default_factory=set)

    def __post_init__(self):
        with open(self.path, 'rb') as fh:
            self.digest = hashlib.sha256(fh.read()).hexdigest()


def brought():
    """The plant a user brought to the running pipeline, or None."""
    return _BROUGHT.get()


@contextlib.contextmanager
def bring(plant):
    """Runs the block with `plant` (a BroughtPlant, or None: ours) in place of our plant FMU."""
    token = _BROUGHT.set(plant)
    try:
        yield plant
    finally:
        _BROUGHT.reset(token)


def key():
    """What the pipelines' caches are keyed by: the device seed and, for a brought plant, its
    file's digest and settings."""
    b = brought()
    return current() if b is None else (current(), b.digest, tuple(sorted(b.params.items())))


def current() -> int:
    """The device seed of the running pipeline (0: the nominal design)."""
    return _DEVICE.get()


@contextlib.contextmanager
def fabricated(seed: int):
    """Runs the block on the fabricated device `seed` (0: the design)."""
    seed = int(seed)
    if seed < 0:
        raise ValueError(f'device_seed = {seed} must not be negative (0 is the nominal design)')
    token = _DEVICE.set(seed)
    try:
        yield seed
    finally:
        _DEVICE.reset(token)


def with_device(params: dict, declared, path=None) -> dict:
    """`params` with this pipeline's `device_seed` added, if the FMU declares the parameter and the
    caller did not set it. On a brought plant (`path` is its file): only the parameters it
    declares, then the user's values."""
    b = brought()
    if b is not None and path is not None and str(path) == str(b.path):
        kept = {k: v for k, v in params.items() if k in declared}
        b.dropped.update(k for k in params if k not in declared)
        params = dict(kept, **b.params)
    if 'device_seed' in declared and 'device_seed' not in params:
        return dict(params, device_seed=current())
    return params


_MEASURED = {}


def ring_frequency(plant_params, h, n):
    """The free frequency [Hz] of a MicroScannerPlant with `plant_params` (a start angle, no
    drive): zero crossings of its ring-down over n steps of h. Cached per device and settings."""
    from . import fmu_path
    from .slave import Slave
    import numpy as np
    k = (key(), tuple(sorted(plant_params.items())), h, n)
    if k not in _MEASURED:
        with Slave(fmu_path('MicroScannerPlant'), 'ring', **plant_params) as pl:
            vr = [pl.vr['theta']]
            th = np.empty(n)
            for i in range(n):
                pl.fmu.doStep(currentCommunicationPoint=i * h, communicationStepSize=h)
                th[i] = pl.fmu.getReal(vr)[0]
        up = np.nonzero((th[:-1] < 0) & (th[1:] >= 0))[0]
        if len(up) < 3:
            raise RuntimeError(f'no free oscillation found in the ring-down of {plant_params} ({n} steps of {h} s)')
        tc = (up + 1 - th[up + 1] / (th[up + 1] - th[up])) * h
        _MEASURED[k] = float((len(tc) - 1) / (tc[-1] - tc[0]))
    return _MEASURED[k]


def frequency_scale(plant_params, h, n):
    """The fabricated device's free frequency over the design's (device 0), both measured by the
    same ring-down (`ring_frequency`): what a lab does before it sets a drive designed for the
    design device. Exactly 1 on the design; a brought plant is measured against our design."""
    if current() == 0 and brought() is None:
        return 1.0
    f = ring_frequency(plant_params, h, n)
    with fabricated(0), bring(None):
        f0 = ring_frequency(plant_params, h, n)
    return f / f0
