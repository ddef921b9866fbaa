"""Monte Carlo sweeps of the closed loop (a local pool of forked processes or threads, or
Dask), and robust gain tuning.

``run_sweep(spec, out=None, scheduler=None, workers=None)`` runs every combination x draw of
a spec (:mod:`ehservo.sweep.spec`) in threads or on a Dask cluster and returns one row per run;
``tune(spec, out)`` searches controller gains for a robust cost (:mod:`ehservo.sweep.tune`).
"""

from ._local import ThreadClient, local_client, run_rows, start_rows
from .engine import NoWorkerError, SweepExistsError, load_results, run_batch, run_sweep
from .spec import SpecError, SweepSpec, load_spec
from .summary import summary_table, write_summary
from .tune import tune

__all__ = ["NoWorkerError", "SpecError", "SweepExistsError", "SweepSpec", "ThreadClient",
           "load_results", "load_spec", "local_client", "run_batch", "run_rows", "run_sweep",
           "start_rows", "summary_table", "tune", "write_summary"]
