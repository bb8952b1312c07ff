"""What the report asks of a case. `memscosim.report` runs the sections of every case in
`report.CASES` (in order), then the shared ones, and writes each case's coupled system as an SSP
package run once by the Rust runner; nothing there knows which case it is looking at.

A case package (`memscosim.case_a`, `case_b`, `case_c`) exposes `CASE`, an instance of a `Case`
subclass:

- `name`: 'a', 'b' or 'c', the key of its coupled system in `memscosim.ssp.SYSTEMS` and its
  row in the SSP table;
- `sections`: its report sections, in report order (`Section`);
- `ssp_kwargs()`: the keyword arguments of its SSP system from this run's identification (e.g.
  the estimator's parameters; {} where the system finds them itself); a missing identification
  file is a `memscosim.identification.MissingIdentification` naming it, never an estimator-less
  package or a fill-in from the truth;
- `ssp_stop(quick)`: the stop time of its runner run (None: the package's own);
- `ssp_note(res)`: one line on the estimate's accuracy in the runner's result columns `res`.
"""
import importlib


class Section:
    """One report section: `name` (its key in run.json and for --only), `target` the function
    that writes its files into the output folder and returns (markdown lines, parameters) — a
    callable or 'module:function', imported when the section runs, so that a section that fails
    to import fails alone — and `quick`, whether the --quick variant runs it. Every section
    function takes (out_dir, quick=False, scheduler=None, workers=None)."""

    def __init__(self, name, target, quick=True):
        self.name, self.target, self.quick = name, target, quick

    def function(self):
        if callable(self.target):
            return self.target
        module, fn = self.target.split(':')
        return getattr(importlib.import_module(module), fn)

    def run(self, out_dir, quick=False, scheduler=None, workers=None):
        return self.function()(out_dir, quick=quick, scheduler=scheduler, workers=workers)


class Case:
    """The interface (module doc); the defaults suit a case without an identified estimator."""
    name = ''
    sections = ()

    def ssp_kwargs(self):
        return {}

    def ssp_stop(self, quick):
        return None

    def ssp_note(self, res):
        return ''

    @staticmethod
    def last_window(res, window):
        """(estimate, truth) of theta over the last `window` seconds of a runner result."""
        t = res['time']
        m = t > t[-1] - window
        return res['estimator.theta'][m], res['plant.theta'][m]
