"""Case C: shared drive/sense electrodes of the endomicroscope scanner, AMDM, EKF vs UKF (SPEC §6;
dissertation ch. 5).

    cosim    the coupled master MicroScannerPlant -> AmdmCircuit -> ScannerEstimator, replay, scores
    ident    identification from simulated experiments (PSD reference, ring-down, lumped model, Q)
    amdm     the AMDM sensing circuit alone (spectra, lumped model; its report section)
    report   Table 5.3 and the studies (its report section; `python -m memscosim.case_c.report`)

`CASE` is what the report asks of it (memscosim.case)."""
import numpy as np

from ..case import Case, Section


class CaseC(Case):
    name = 'c'
    sections = (Section('case_c', 'memscosim.case_c.report:report_section'),
                Section('amdm', 'memscosim.case_c.amdm:section'))

    def ssp_kwargs(self):
        # this run's identified UKF (a MissingIdentification naming the file if it is missing)
        from .report import estimator_file_params
        return {'estimator': estimator_file_params()}

    def ssp_stop(self, quick):
        return 0.02 if quick else 0.1

    def ssp_note(self, res):
        e, tr = self.last_window(res, 0.005)
        r, rm = np.sqrt(np.mean((e - tr) ** 2)), np.sqrt(np.mean((e + tr) ** 2))
        # SPEC 6.6: the sign is not observable; the estimate starts at 0
        return (f'θ RMSE {min(r, rm):.2e} rad over the last 5 ms, aligned by sign ({"same" if r <= rm else "opposite"} '
                f'sign: the estimator starts at 0, SPEC 6.6), amplitude {np.max(np.abs(tr)):.3f} rad')


CASE = CaseC()
