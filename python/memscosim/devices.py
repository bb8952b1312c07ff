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
"""
import contextlib
import contextvars

_DEVICE = contextvars.ContextVar('device_seed', default=0)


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


def with_device(params: dict, declared) -> dict:
    """`params` with this pipeline's `device_seed` added, if the FMU declares the parameter and the
    caller did not set it."""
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
    key = (current(), tuple(sorted(plant_params.items())), h, n)
    if key not in _MEASURED:
        with Slave(fmu_path('MicroScannerPlant'), 'ring', **plant_params) as pl:
            vr = [pl.vr['theta']]
            th = np.empty(n)
            for k in range(n):
                pl.fmu.doStep(currentCommunicationPoint=k * h, communicationStepSize=h)
                th[k] = pl.fmu.getReal(vr)[0]
        up = np.nonzero((th[:-1] < 0) & (th[1:] >= 0))[0]
        if len(up) < 3:
            raise RuntimeError(f'no free oscillation found in the ring-down of {plant_params} ({n} steps of {h} s)')
        tc = (up + 1 - th[up + 1] / (th[up + 1] - th[up])) * h
        _MEASURED[key] = float((len(tc) - 1) / (tc[-1] - tc[0]))
    return _MEASURED[key]


def frequency_scale(plant_params, h, n):
    """The fabricated device's free frequency over the design's (device 0), both measured by the
    same ring-down (`ring_frequency`): what a lab does before it sets a drive designed for the
    design device. Exactly 1 on the design."""
    if current() == 0:
        return 1.0
    f = ring_frequency(plant_params, h, n)
    with fabricated(0):
        f0 = ring_frequency(plant_params, h, n)
    return f / f0
