"""Case B: threshold sensing on the electrostatic micro-scanner (SPEC §5; dissertation ch. 4).

    cosim    the power-cut-off master MicroScannerPlant -> CombSensor -> ThresholdEstimator, the
             estimator replayed on records, and its detector alone (`detect`)
    ident    identification from simulated experiments (PSD reference, ring-down, profile, DOG)
    report   Table 4.3, the detection statistics, the parametric studies (Figs. 4.5-4.12)

`CASE` is what the report asks of it (memscosim.case)."""
import numpy as np

from ..case import Case, Section


class CaseB(Case):
    name = 'b'
    sections = (Section('case_b', 'memscosim.case_b.report:section'),)

    def ssp_kwargs(self):
        # this run's identification (a MissingIdentification naming the file if it is missing)
        from .ident import estimator_params
        from .report import _params
        return {'estimator': estimator_params(_params())}

    def ssp_note(self, res):
        e, tr = self.last_window(res, 0.08)
        return f'θ RMSE {np.sqrt(np.mean((e - tr) ** 2)):.2e} rad over the last 80 ms (after the cut)'


CASE = CaseB()
