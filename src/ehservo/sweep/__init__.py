"""Monte Carlo sweeps of the closed loop (threads of this process, or Dask), and robust gain
tuning.

``run_sweep(spec, out=None, scheduler=None, workers=None)`` runs every combination x draw of
a spec (:mod:`ehservo.sweep.spec`) in threads or on a Dask cluster and returns one row per run;
``tune(spec, out)`` searches controller gains for a robust cost (:mod:`ehservo.sweep.tune`).
"""

from ._local import run_rows
from .engine import NoWorkerError, SweepExistsError, load_results, run_batch, run_sweep
from .spec import SpecError, SweepSpec, load_spec
from .summary import summary_table, write_summary
from .tune import tune

__all__ = ["NoWorkerError", "SpecError", "SweepExistsError", "SweepSpec", "load_results",
           "load_spec", "run_batch", "run_rows", "run_sweep", "summary_table", "tune",
           "write_summary"]
