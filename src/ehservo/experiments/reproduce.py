"""``ehservo paper``: run every experiment, write figures/, metrics.json and report.md."""

from __future__ import annotations

import os
import threading
import time
from pathlib import Path

import numpy as np

from ..control import LinearStateFeedback, design_params
from ..io.atomic import atomic_output_dir, check_output_dir
from ..plant import BenchParams, linearize
from ._forked import start_call
from .band import band_lines, start_bands, write_bands_json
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
        side studies, in other processes or threads) and ``bands``.
    """
    final = Path(out_dir)
    check_output_dir(final, what="out_dir")  # refuse an unusable folder before simulating
    plant = BenchParams()
    results, metrics = {}, {}
    t0 = time.perf_counter()
    total = len(EXPERIMENTS)
    # the band's runs go on beside the experiments, the side studies and the figures, in
    # the local pool (worker processes forked here, before any other thread exists, or
    # threads); joined before the report needs them
    band_job = start_bands(quick=quick, seed=seed) if band else None
    try:
        for i, exp in enumerate(EXPERIMENTS):
            if progress:
                progress(i, total, exp.id)
            r = run_experiment(exp, seed=seed, quick=quick, plant_params=plant)
            results[exp.id] = r
            metrics[exp.id] = r.metrics
        with atomic_output_dir(final, members=OUTPUT_SET, what="out_dir") as out:
            # the figures, the Bode plot and the sensitivity study need only the runs above: they
            # go on beside the side studies in a process forked from this one (matplotlib and
            # python-control, pure Python: with a lock of their own), or a thread where
            # processes do not fork
            cancel = threading.Event()
            fig_jobs = _start_figures(out, results, plant, quick, cancel)
            try:
                studies = run_studies(plant, seed=seed, quick=quick)
                studies["imperfections"] = imperfection_study(plant, seed=seed, quick=quick)
                studies["laws"] = law_study(seed=seed, quick=quick)  # issue 18: every law/estimate
                seconds = time.perf_counter() - t0
                if progress:
                    progress(total, total, "figures")
                figures, studies["sensitivity"] = _join_figures(fig_jobs)
            except BaseException:
                for job in fig_jobs:
                    job.stop()  # stop the figures before the folder is removed
                raise
            paths = _write_outputs(out, results, metrics, studies, plant, seed, quick, command,
                                   seconds, band_job, figures)
    except BaseException:
        if band_job is not None:
            band_job.stop()  # no runs left going on after a failure or Ctrl-C
        raise
    bands = band_job.result() if band_job is not None else None
    # the set now lives in the final folder: report the final paths
    paths = {k: ([final / p.relative_to(out) for p in v] if isinstance(v, list)
                 else final / v.relative_to(out)) for k, v in paths.items()}
    return {"results": results, "metrics": metrics, "seconds": seconds, "paths": paths,
            "bands": bands}


#: the runs each figure process draws: two groups, each holding every run its figures need,
#: in the order :func:`ehservo.experiments.figures.write_figures` draws them (the sine runs'
#: figures come first), so that the two lists of paths, joined, are in that order
FIGURE_GROUPS = (("sine-linear-ard", "sine-linear-central", "sine-backstepping-ard",
                  "sine-backstepping-central"),
                 ("quintic-linear-ard", "quintic-backstepping-ard",
                  "sine-desired-compensation-ard", "quintic-desired-compensation-ard"))


def _figures(out: Path, results, plant, quick, cancel, group=None):
    """Figures of the runs of ``FIGURE_GROUPS[group]`` (every run with None) and, in group 0
    (or with None), the sensitivity study; in group 1 (or with None) the Bode plot, last:
    (paths, study or None). matplotlib is imported here, in the figure process or thread."""
    from .figures import write_figures

    fig_dir = out / "figures"
    fig_dir.mkdir(exist_ok=True)
    mine = results if group is None else {k: v for k, v in results.items()
                                          if k in FIGURE_GROUPS[group]}
    figures = write_figures(mine, fig_dir, cancel=cancel)
    sens = None
    if group in (None, 0):
        sens = sensitivity_study(plant, design_params(plant), results, quick)
    if group in (None, 1):
        write_bode(fig_dir / "sensitivity_bode.png", plant, figures)
    return figures, sens


def _start_figures(out: Path, results, plant, quick, cancel) -> list:
    """The figure work in two processes forked from this one (each with its own GIL), or in
    one thread where processes do not fork; a list of calls (``result()``, ``stop()``)."""
    from ..sweep._local import POOL_ENV, fork_available

    grouped = {k for g in FIGURE_GROUPS for k in g}
    forked = fork_available() and os.environ.get(POOL_ENV, "").strip().lower() != "threads"
    if not forked or not set(results) <= grouped:
        return [start_call(_figures, name="ehservo-figures", out=out, results=results,
                           plant=plant, quick=quick, cancel=cancel)]
    (out / "figures").mkdir()
    return [start_call(_figures, name=f"ehservo-figures-{g}", out=out, results=results,
                       plant=plant, quick=quick, cancel=cancel, group=g)
            for g in range(len(FIGURE_GROUPS))]


def _join_figures(jobs):
    """(paths in write_figures' order with the Bode plot last, sensitivity study)."""
    figures, sens = [], None
    for job in jobs:
        paths, study = job.result()
        figures += paths
        sens = study if study is not None else sens
    return figures, sens


def _write_outputs(out: Path, results, metrics, studies, plant, seed, quick, command,
                   seconds, bands, figures) -> dict:
    if bands is not None:  # the band, run beside the above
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
