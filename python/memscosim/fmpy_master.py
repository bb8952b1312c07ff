"""A fixed-step master in Python on fmpy for any of the SSP systems of memscosim.ssp: the ordering
of SPEC §2 (cosim-runner's `spec` algorithm, case_a/cosim.py's), call for call, so that it gives
the Rust runner's bits. It is the "fmpy master" of the benchmark for every case (tests/bench_runner.py):
case A's own master (case_a.cosim.run) is one hand-written instance of it; cases B and C drive
their plants through trial-specific masters (hold states, cuts) that have no package of their own.

    run(system, ssp_path, stop) -> (columns, rows as a numpy array, wall seconds of the loop)

At each communication point every output describes t_k: the outputs of components without
direct feedthrough were read after their previous step (or after initialisation); the
feedthrough components get their inputs and are read, in topological order; every other
component gets its inputs; every component is stepped over [t_k, t_k + h]; the non-feedthrough
outputs are read. Row k: t_k, then every connector in document order as it stood when step k had
been taken (cosim-runner/src/master.rs).
"""
import time

import numpy as np
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave

from . import ssp


def _feedthrough_order(comps):
    ft = [c for c in comps if c['feedthrough']]
    owner = {s: c for c in comps for s in c['out_slot']}
    done = []
    while len(done) < len(ft):
        nxt = next((c for c in ft if c not in done and all(
            owner.get(s) is None or not owner[s]['feedthrough'] or owner[s] in done for s in c['in_src'])), None)
        if nxt is None:
            raise ValueError('algebraic loop between the feedthrough components')
        done.append(nxt)
    return done


def run(system, ssp_path, stop, fmu_dir=ssp.FMU_DIR):
    import os
    fmus = {ident: os.path.join(fmu_dir, ident + '.fmu') for _, ident, _ in system['components']}
    models = {ident: read_model_description(p) for ident, p in fmus.items()}
    cons = ssp._connectors(system, models)
    h = system['step']
    # slots: one per connector, document order
    columns, slot_of = ['time'], {}
    for comp, _, _ in system['components']:
        for name, _, _ in cons[comp]:
            slot_of[(comp, name)] = len(columns) - 1
            columns.append(f'{comp}.{name}')
    src_of = {}
    for a, b in system['connections']:
        ca, va = a.split('.', 1)
        cb, vb = b.split('.', 1)
        src_of[slot_of[(cb, vb)]] = slot_of[(ca, va)]
    comps = []
    for comp, ident, _ in system['components']:
        md = models[ident]
        vr = {v.name: v.valueReference for v in md.modelVariables}
        kinds = {v.name: v.type for v in md.modelVariables}
        fmu = FMU2Slave(guid=md.guid, unzipDirectory=extract(fmus[ident]),
                        modelIdentifier=md.coSimulation.modelIdentifier, instanceName=comp)
        fmu.instantiate()
        c = dict(name=comp, fmu=fmu, vr=vr, kinds=kinds, feedthrough=comp in system['feedthrough'],
                 in_vr=[], in_slot=[], in_src=[], out_vr=[], out_slot=[])
        for name, causality, _ in cons[comp]:
            s = slot_of[(comp, name)]
            if causality == 'input':
                c['in_vr'].append(vr[name])
                c['in_slot'].append(s)
                c['in_src'].append(src_of[s])
            else:
                c['out_vr'].append(vr[name])
                c['out_slot'].append(s)
        comps.append(c)
    by_name = {c['name']: c for c in comps}
    for c in comps:
        c['fmu'].setupExperiment(startTime=0.0)
    for full, value in ssp.parameters(ssp_path).items():
        comp, var = full.split('.', 1)
        c = by_name[comp]
        r, kind = [c['vr'][var]], c['kinds'][var]
        if kind == 'Real':
            c['fmu'].setReal(r, [float(value)])
        elif kind == 'Integer':
            c['fmu'].setInteger(r, [int(value)])
        elif kind == 'Boolean':
            c['fmu'].setBoolean(r, [bool(value)])
        else:
            c['fmu'].setString(r, [str(value)])
    for c in comps:
        c['fmu'].enterInitializationMode()
        c['fmu'].exitInitializationMode()
    slots = [0.0] * (len(columns) - 1)

    def read(c):
        if c['out_vr']:
            for s, x in zip(c['out_slot'], c['fmu'].getReal(c['out_vr'])):
                slots[s] = x

    def write(c):
        if c['in_vr']:
            vals = [slots[s] for s in c['in_src']]
            for s, x in zip(c['in_slot'], vals):
                slots[s] = x
            c['fmu'].setReal(c['in_vr'], vals)

    order = _feedthrough_order(comps)
    rest = [c for c in comps if not c['feedthrough']]
    n = int(round(stop / h))
    rows = np.empty((n, len(columns)))
    wall = time.perf_counter()
    for c in rest:
        read(c)
    for k in range(n):
        t = k * h
        for c in order:
            write(c)
            read(c)
        for c in rest:
            write(c)
        for c in comps:
            c['fmu'].doStep(currentCommunicationPoint=t, communicationStepSize=h)
        for c in rest:
            read(c)
        rows[k, 0] = t
        rows[k, 1:] = slots
    wall = time.perf_counter() - wall
    for c in comps:
        c['fmu'].terminate()
        c['fmu'].freeInstance()
    return columns, rows, wall
