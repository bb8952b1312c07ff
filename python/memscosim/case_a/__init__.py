"""Case A: in-situ gyroscope calibration on the piezo micro-stage (SPEC §4; dissertation ch. 3).

    cosim        the coupled master PiezoStagePlant -> ParallelPlateSensor -> StageEstimator
    ident        identification from simulated experiments (LDV reference, stepped sine, R, Q)
    calib        the gyro calibration (Table 3.6, Fig. 3.15)
    compare      estimator variants on one record
    sensitivity  the Fig. 3.16 Monte-Carlo sweep (Dask)
    offaxis      off-axis rejection of the sensing circuit (Table 3.4)
    report       the report section (Tables 3.3-3.6, Figs. 3.11-3.16)

`CASE` is what the report asks of it (memscosim.case)."""
import numpy as np

from ..case import Case, Section


class CaseA(Case):
    name = 'a'
    sections = (Section('table_3_4', 'memscosim.case_a.offaxis:section'),
                Section('case_a', 'memscosim.case_a.report:section'))

    def ssp_note(self, res):
        # the package reads the identification's parameter file itself (ssp.SYSTEMS['a'])
        e, tr = res['estimator.omega'][1:], res['plant.omega_y'][1:]
        return f'ω RMSE {np.sqrt(np.mean((e[len(e) // 10:] - tr[len(tr) // 10:]) ** 2)):.4f} rad/s after 2 ms'


CASE = CaseA()
