"""``ehservo paper``: run every experiment, write figures/, metrics.json and report.md."""

from __future__ import annotations

import concurrent.futures
import contextlib
import gc
import threading
import time
from pathlib import Path

import numpy as np
from threadpoolctl import threadpool_limits

from ..control import LinearStateFeedback, design_params
from ..io.atomic import atomic_output_dir, check_output_dir
from ..plant import BenchParams, linearize
from ._runs import RunCache
from .band import band_lines, run_bands, write_bands_json
from .discussion import discussion, linear_sine_error_prediction
from .imperfections import study as imperfection_study
from .laws import law_study, law_study_lines
from .paper import (
    EXPERIMENTS,
    SINE_AMPLITUDE,
    SINE_FREQUENCY,
    run_experiment,
    trajectory_config,
)
from .report import write_metrics_json, write_report
from .sensitivity import sensitivity_study, write_bode
from .studies import run_studies

__all__ = ["OUTPUT_SET", "reproduce"]

#: entries of the output folder written (and replaced as one set) by :func:`reproduce`
OUTPUT_SET = ("figures", "metrics.json", "report.md", "bands.json")


def reproduce(out_dir="results", seed: int = 0, quick: bool = False, progress=None,
              command: str = "ehservo paper", band: bool = True) -> dict:
    """Run the paper's experiments in simulation and write the outputs.

    Parameters
    ----------
    out_dir : str or pathlib.Path
        Output folder (created). Its output set (``OUTPUT_SET``) is written to a temporary
        sibling folder and renamed into place only when complete
        (:func:`ehservo.io.atomic.atomic_output_dir`): an interrupted or failed call leaves the
        previous complete set or nothing. Other entries of the folder are kept.
    seed : int
        Sensor-noise seed (runs repeat exactly).
    quick : bool
        Shorten the runs (for tests and a first look).
    progress : callable or None
        ``progress(done, total, label)``, called before and after each run.
    command : str
        The command line recorded in the report.
    band : bool
        Also run the Monte Carlo band of each paper number (bands.json and a report
        section; :mod:`ehservo.experiments.band`).

    Returns
    -------
    dict
        ``results`` (ID -> SimulationResult), ``metrics``, ``paths``, ``seconds``
        (wall-clock time of the experiments and the side studies; the band's runs go on
        beside them, and the figures, the Bode plot and the sensitivity study beside the
        side studies, in other threads) and ``bands``.
    """
    final = Path(out_dir)
    check_output_dir(final, what="out_dir")  # refuse an unusable folder before simulating
    # OpenBLAS's worker threads only spin here (the matrices are 6 x 6 to 4000 x 6): about
    # 1.5 s of CPU taken from this call's own threads on 2 cores, for the same results
    with threadpool_limits(limits=1, user_api="blas"), _fewer_collections():
        return _reproduce(final, seed, quick, progress, command, band)


@contextlib.contextmanager
def _fewer_collections(gen0: int = 7000):
    """Python's cyclic garbage collector run less often for the call (its first threshold
    raised to ``gen0`` allocations, from 700 by default; restored after). Its passes hold
    the GIL: 0.4-0.7 s of them in an ``ehservo paper``, four of them full passes over the
    imported modules' objects, against 0.2-0.4 s with this (the figures, python-control and
    the studies allocate many small objects)."""
    old = gc.get_threshold()
    gc.set_threshold(max(old[0], gen0), *old[1:])
    try:
        yield
    finally:
        gc.set_threshold(*old)


def _reproduce(final: Path, seed, quick, progress, command, band) -> dict:
    plant = BenchParams()
    sim = RunCache()  # a run that several studies need is simulated once
    results, metrics = {}, {}
    t0 = time.perf_counter()
    total = len(EXPERIMENTS)
    # the band's runs (threads, the compiled loop without the GIL) go on beside the
    # experiments, the side studies and the figures; joined before the report needs them.
    # Forked workers (the sweeps' default), and the figures in forked processes, were
    # measured slower here: 12-18 s wall and 15-19 s of CPU against 10-14 s and 13-15 s
    # (benchmarks/bench_paper.py, load average 3-5)
    band_job = _start(run_bands, quick=quick, seed=seed, threads=True) if band else None
    for i, exp in enumerate(EXPERIMENTS):
        if progress:
            progress(i, total, exp.id)
        r = run_experiment(exp, seed=seed, quick=quick, plant_params=plant, sim=sim)
        results[exp.id] = r
        metrics[exp.id] = r.metrics
    with atomic_output_dir(final, members=OUTPUT_SET, what="out_dir") as out:
        # the figures, the Bode plot and the sensitivity study need only the runs above: they
        # go on in a thread (matplotlib and python-control) beside the side studies, whose
        # compiled loops run without the GIL
        cancel = threading.Event()
        fig_job = _start(_figures, name="ehservo-figures", out=out, results=results,
                         plant=plant, quick=quick, cancel=cancel)
        try:
            studies = run_studies(plant, seed=seed, quick=quick, sim=sim)
            studies["imperfections"] = imperfection_study(plant, seed=seed, quick=quick,
                                                          sim=sim)
            # issue 18: every law with every estimate
            studies["laws"] = law_study(seed=seed, quick=quick, sim=sim)
            seconds = time.perf_counter() - t0
            if progress:
                progress(total, total, "figures")
            figures, studies["sensitivity"] = fig_job.result()
        except BaseException:
            cancel.set()  # stop the figures within one figure before the folder is removed
            concurrent.futures.wait([fig_job])
            raise
        paths = _write_outputs(out, results, metrics, studies, plant, seed, quick, command,
                               seconds, band_job, figures)
    bands = band_job.result() if band_job is not None else None
    # the set now lives in the final folder: report the final paths
    paths = {k: ([final / p.relative_to(out) for p in v] if isinstance(v, list)
                 else final / v.relative_to(out)) for k, v in paths.items()}
    return {"results": results, "metrics": metrics, "seconds": seconds, "paths": paths,
            "bands": bands}


def _figures(out: Path, results, plant, quick, cancel):
    """The figures (with the Bode plot last) and the sensitivity study: (paths, study).
    matplotlib is imported here, in the figure thread."""
    from .figures import write_figures

    fig_dir = out / "figures"
    fig_dir.mkdir()
    figures = write_figures(results, fig_dir, cancel=cancel)
    sens = sensitivity_study(plant, design_params(plant), results, quick)
    write_bode(fig_dir / "sensitivity_bode.png", plant, figures)
    return figures, sens


def _start(fn, name="ehservo-band", **kwargs) -> concurrent.futures.Future:
    """``fn(**kwargs)`` in a new thread named ``name``; its Future (the thread ends with the
    call)."""
    pool = concurrent.futures.ThreadPoolExecutor(1, thread_name_prefix=name)
    try:
        return pool.submit(fn, **kwargs)
    finally:
        pool.shutdown(wait=False)


def _write_outputs(out: Path, results, metrics, studies, plant, seed, quick, command,
                   seconds, bands, figures) -> dict:
    if isinstance(bands, concurrent.futures.Future):  # the band, run beside the above
        bands = bands.result()
    # the linear law's lag on the sine, predicted from its closed-loop transfer function
    law = LinearStateFeedback.design(design_params(plant))
    pred = linear_sine_error_prediction(law, SINE_AMPLITUDE, SINE_FREQUENCY)
    config = {"command": command, "seed": seed, "quick": quick,
              "simulation_seconds": round(seconds, 2), "trajectories": trajectory_config(quick),
              "linear_law_predicted_mean_abs_error_m": pred}
    for exp_id, r in results.items():
        config[exp_id] = r.config
    write_metrics_json(out / "metrics.json", metrics, config, studies)
    w_c = float(np.min(np.abs(np.roots([1.0, law.a1 + law.b0 * law.K_a,
                                        law.a2 + law.b0 * law.K_v, law.b0 * law.K_y]))))
    ev = np.linalg.eigvals(linearize(plant, y0=0.0, form="pressure").A)
    osc = ev[np.abs(ev.imag) > 1.0]
    zeta_h = float(-osc[0].real / abs(osc[0])) if osc.size else None
    write_report(out / "report.md", metrics, plant, config,
                 discussion(metrics, quick, pred, studies, w_c=w_c, zeta_h=zeta_h,
                            sens=studies["sensitivity"])
                 + "\n\n" + studies["imperfections"]["text"], figures,
                 studies, extra_sections=law_study_lines(studies["laws"])
                 + (band_lines(bands) if bands else []), bands=bands)
    out_paths = {"figures": figures, "metrics": out / "metrics.json", "report": out / "report.md"}
    if bands:
        write_bands_json(out / "bands.json", bands)
        out_paths["bands"] = out / "bands.json"
    return out_paths
