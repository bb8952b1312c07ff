"""One FMU instance driven step by step through fmpy's FMU2Slave, on the grid t = n*h."""
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave

from .devices import with_device

_EXTRACTED = {}


def unpacked(path):
    """Model description and extraction folder of an FMU (extracted once per process)."""
    if path not in _EXTRACTED:
        _EXTRACTED[path] = (read_model_description(path), extract(path))
    return _EXTRACTED[path]


class Slave:
    """An initialised co-simulation instance; parameters are set before initialisation."""

    def __init__(self, path, name='instance', start_time=0.0, **params):
        md, unzipdir = unpacked(path)
        self.md = md
        self.vr = {v.name: v.valueReference for v in md.modelVariables}
        self.types = {v.name: v.type for v in md.modelVariables}
        self.fmu = FMU2Slave(guid=md.guid, unzipDirectory=unzipdir,
                             modelIdentifier=md.coSimulation.modelIdentifier, instanceName=name)
        self.fmu.instantiate()
        self.fmu.setupExperiment(startTime=start_time)
        self.set(**with_device(params, self.types, path))
        self.fmu.enterInitializationMode()
        self.fmu.exitInitializationMode()
        self.t0 = start_time
        self.n = 0
        self.h = None

    def set(self, **values):
        for k, v in values.items():
            t = self.types[k]
            if t == 'Real':
                self.fmu.setReal([self.vr[k]], [float(v)])
            elif t == 'Integer':
                self.fmu.setInteger([self.vr[k]], [int(v)])
            elif t == 'Boolean':
                self.fmu.setBoolean([self.vr[k]], [bool(v)])
            else:
                self.fmu.setString([self.vr[k]], [str(v)])

    def get(self, *names):
        return self.fmu.getReal([self.vr[n] for n in names])

    def step(self, h):
        """One communication step from t0 + n*h (n counted here, so time never drifts)."""
        if self.h != h:
            self.t0, self.n, self.h = self.time, 0, h
        self.fmu.doStep(currentCommunicationPoint=self.t0 + self.n * h, communicationStepSize=h)
        self.n += 1

    @property
    def time(self):
        return self.t0 + self.n * (self.h or 0.0)

    def close(self):
        self.fmu.terminate()
        self.fmu.freeInstance()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
