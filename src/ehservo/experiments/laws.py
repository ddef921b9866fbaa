"""Every control law with every estimate, on the ideal and on the typical bench (issue 18).

``ehservo paper`` runs the five laws (eq. (22) ``linear``, eq. (16) ``backstepping``,
``desired_compensation``, ``adaptive_robust``, ``servo``) fed by the ARD, by ``auto`` and by the
plant's true states (``exact``) on the paper's sine and quintic, on ``BenchParams()`` and on
``BenchParams.typical_bench()``. IDs follow the experiments' pattern,
``{trajectory}-{law}-{differentiator}`` (``sine-adaptive-robust-ard``,
``quintic-servo-ard``), one table per bench. It also gives each law's sampled-loop margins
(:func:`ehservo.analysis.margins`) and fits the paper's two unknowns on one number each:
the linear law's slow pole (the paper does not give its poles) and the bench's valve-gain
error under eq. (16), each fitted on the paper's sine error, then used to predict the quintic's
static and maximum errors.
"""

from __future__ import annotations

import math

from ..analysis.margins import margins
from ..control import LinearStateFeedback, design_params
from ..plant import BenchParams
from ..simulation import simulate
from .paper import PAPER_RESULTS, paper_trajectories

__all__ = ["GRID_DIFFERENTIATORS", "GRID_LAWS", "law_study", "law_study_lines"]

#: the laws of the grid, in the order of the report
GRID_LAWS = ("linear", "backstepping", "desired_compensation", "adaptive_robust", "servo")
#: the estimates each law is fed
GRID_DIFFERENTIATORS = ("ard", "exact", "auto")
_KEYS = ("mean_abs_error_m", "max_abs_error_m", "static_error_m", "u_total_variation_per_s",
         "diverged")


def _id(traj, law, diff):
    return f"{traj}-{law.replace('_', '-')}-{diff}"


def _grid(bench, seed, quick, sim=simulate):
    """Every law with every estimate, by name: ``"auto"`` as ``simulate`` runs it (its bank
    restricted to the filters that keep the law's linearised loop stable,
    :mod:`ehservo.simulation.loop_safe`; the bank and the members are cached)."""
    tr = paper_trajectories(quick)
    out = {}
    for law in GRID_LAWS:
        for diff in GRID_DIFFERENTIATORS:
            for name, traj in tr.items():
                m = sim(traj, law, diff, seed=seed, plant_params=bench).metrics
                out[_id(name, law, diff)] = {k: m[k] for k in _KEYS}
    return out


def _bisect(f, lo, hi, target, n=12, log=False):
    """x in [lo, hi] with f(x) = target for f monotonic on it (bisection, n steps)."""
    flo = f(lo) - target
    for _ in range(n):
        mid = math.sqrt(lo * hi) if log else 0.5 * (lo + hi)
        fm = f(mid) - target
        if (fm < 0) == (flo < 0):
            lo, flo = mid, fm
        else:
            hi = mid
    return math.sqrt(lo * hi) if log else 0.5 * (lo + hi)


def _fits(seed, quick, n_seeds=3):
    """Fit one unknown per law on the paper's sine error, predict the quintic's two errors."""
    tr = paper_trajectories(quick)
    plant = BenchParams()
    design = design_params(plant)
    out = {}

    def lin(w_c):
        return LinearStateFeedback.design(design, poles=_poles(design, w_c))

    def sine_lin(w_c):
        return simulate(tr["sine"], lin(w_c), "ard", seed=seed).metrics["mean_abs_error_m"]

    target = PAPER_RESULTS["sine-linear-ard"]["mean_abs_error_m"]
    w_c = _bisect(sine_lin, 50.0, 400.0, target, log=True)
    q = [simulate(tr["quintic"], lin(w_c), "ard", seed=s).metrics for s in
         range(seed, seed + n_seeds)]
    out["linear"] = {"unknown": "slow pole w_c [rad/s]", "fitted": w_c,
                     "sine_mean_abs_error_m": sine_lin(w_c), "paper": PAPER_RESULTS[
                         "quintic-linear-ard"],
                     "static_error_m": [m["static_error_m"] for m in q],
                     "max_abs_error_m": [m["max_abs_error_m"] for m in q]}

    def model(ratio):
        return design.replace(R=ratio * design.R)

    def sine_bs(ratio):
        return simulate(tr["sine"], "backstepping", "ard", seed=seed,
                        model_params=model(ratio)).metrics["mean_abs_error_m"]

    target = PAPER_RESULTS["sine-backstepping-ard"]["mean_abs_error_m"]
    ratio = _bisect(sine_bs, 1.0, 1.5, target)
    q = [simulate(tr["quintic"], "backstepping", "ard", seed=s,
                  model_params=model(ratio)).metrics for s in range(seed, seed + n_seeds)]
    out["backstepping"] = {"unknown": "model valve gain R_m / R [-]", "fitted": ratio,
                           "sine_mean_abs_error_m": sine_bs(ratio),
                           "paper": PAPER_RESULTS["quintic-backstepping-ard"],
                           "static_error_m": [m["static_error_m"] for m in q],
                           "max_abs_error_m": [m["max_abs_error_m"] for m in q]}
    return out


def _poles(design, w_c):
    from ..control.linear import default_poles
    from ..plant import linearize

    p = default_poles(linearize(design, y0=0.0), w_c=w_c)
    return p


def law_study(seed: int = 0, quick: bool = False, *, sim=simulate) -> dict:
    """Run the grid, the margins and the fits; returns plain data for metrics.json.

    Parameters
    ----------
    seed : int
        Sensor-noise seed.
    quick : bool
        Shortened trajectories (as ``ehservo paper --quick``).
    sim : callable
        Called for :func:`ehservo.simulate` in the grid (``ehservo paper``: a
        :class:`~ehservo.experiments._runs.RunCache`, runs shared with the other studies).

    Returns
    -------
    dict
        ``ideal`` and ``typical``: ID -> metrics; ``differentiator``: per law and bench, the
        sine mean errors with each estimate and their largest ratio; ``margins``: per law,
        delay 0 and 1 at mid-stroke; ``fits``: the fit-one-predict-two results.
    """
    grids = {"ideal": _grid(BenchParams(), seed, quick, sim),
             "typical": _grid(BenchParams.typical_bench(), seed, quick, sim)}
    diff = {}
    for bench, g in grids.items():
        for law in GRID_LAWS:
            e = {d: g[_id("sine", law, d)]["mean_abs_error_m"] for d in GRID_DIFFERENTIATORS}
            vals = [v for v in e.values() if v]
            diff[f"{law}, {bench}"] = {**e, "ratio": max(vals) / min(vals) if vals else None}
    marg = {law: {f"delay {d}": _finite(margins(law, 0.0, delay=d, n_freq=4000))
                  for d in (0, 1)} for law in GRID_LAWS}
    return {**grids, "differentiator": diff, "margins": marg, "fits": _fits(seed, quick)}


def _finite(d):
    """The dict with non-finite floats as None (metrics.json is strict JSON)."""
    return {k: (float(v) if math.isfinite(v) else None) for k, v in d.items()}


def _len(v):
    if v is None:
        return "n/a"
    return f"{v * 1e6:.1f} um" if abs(v) < 1e-4 else f"{v * 1e3:.3f} mm"


def law_study_lines(st: dict) -> list:
    """Markdown lines of the study for report.md."""
    lines = ["## Every law, every estimate", "",
             "Sine and quintic (seed as above), each law fed by the ARD, by the plant's true "
             "states (`exact`) and by `auto`; IDs `{trajectory}-{law}-{estimate}` in "
             "metrics.json's `studies.laws`.", ""]
    for bench, title in (("ideal", "Ideal bench (`BenchParams()`)"),
                         ("typical", "Typical bench (`BenchParams.typical_bench()`)")):
        lines += [f"### {title}", "",
                  "| law | estimate | sine mean | sine max | quintic static | quintic max | "
                  "u TV [1/s] |", "|---|---|---|---|---|---|---|"]
        g = st[bench]
        for law in GRID_LAWS:
            for d in GRID_DIFFERENTIATORS:
                s, q = g[_id("sine", law, d)], g[_id("quintic", law, d)]
                tv = s["u_total_variation_per_s"]
                lines.append(f"| {law} | {d} | {_len(s['mean_abs_error_m'])} | "
                             f"{_len(s['max_abs_error_m'])} | {_len(q['static_error_m'])} | "
                             f"{_len(q['max_abs_error_m'])} | "
                             f"{'n/a' if tv is None else f'{tv:.1f}'} |")
        lines.append("")
    lines += ["Does the differentiator matter? (sine mean error, largest over smallest of ARD, "
              "exact and auto; 'matters' above 1.2):", ""]
    for k, d in st["differentiator"].items():
        r = d["ratio"]
        verdict = "n/a" if r is None else ("matters" if r > 1.2 else "does not matter")
        cells = ", ".join(f"{n} {_len(d[n])}" for n in GRID_DIFFERENTIATORS)
        lines.append(f"- {k}: {verdict} (x{r:.2f}: {cells})" if r else f"- {k}: {verdict}")
    matters = [k for k, d in st["differentiator"].items() if d["ratio"] and d["ratio"] > 1.2]
    lines += ["", "In one line: the estimate matters for "
              + (", ".join(matters) if matters else "no law") + "; for every other law and "
              "bench the three estimates give the same sine error within 20 %.", ""]
    lines += ["", "Sampled-loop margins at mid-stroke, exact states, loop broken at the valve "
              "input (`ehservo.analysis.margins`; modulus margin = min |1 + L|, meaningful "
              "when the largest pole radius is below 1):", "",
              "| law | delay [samples] | gain margin | at | phase margin | at | modulus margin "
              "| largest pole radius |", "|---|---|---|---|---|---|---|---|"]
    def f(v, spec, unit=""):
        return "none" if v is None else f"{v:{spec}}{unit}"

    for law, dd in st["margins"].items():
        for dname, m in dd.items():
            lines.append(f"| {law} | {dname.split()[1]} | {f(m['gain_margin_db'], '.2f', ' dB')}"
                         f" | {f(m['gain_margin_hz'], '.1f', ' Hz')} | "
                         f"{f(m['phase_margin_deg'], '.1f', ' deg')} | "
                         f"{f(m['phase_margin_hz'], '.1f', ' Hz')} | "
                         f"{m['modulus_margin']:.3f} | {m['pole_radius']:.4f} |")
    bs = st["margins"]["backstepping"]["delay 0"]
    onset = 10 ** (-bs["gain_margin_db"] / 20)
    lines += ["", f"Eq. (16) divides by the model's g3, so a model valve gain R_m scales its "
              f"loop by R / R_m: its gain margin ({bs['gain_margin_db']:.2f} dB at "
              f"{bs['gain_margin_hz']:.1f} Hz) predicts a limit cycle for R_m / R below "
              f"{onset:.3f} (tests/analysis/test_margins.py checks the onset in simulation).",
              "", "## Fit one, predict two", "",
              "The paper gives neither the linear law's poles nor its bench's valve-gain error. "
              "Each unknown is fitted on the paper's sine mean error (ARD, seed as above), then "
              "the quintic's static and maximum errors are predicted (spread over 3 seeds):", "",
              "| law | unknown | fitted | sine (fit) | quintic static: paper / predicted | "
              "quintic max: paper / predicted |", "|---|---|---|---|---|---|"]
    for law, f in st["fits"].items():
        s, m = f["static_error_m"], f["max_abs_error_m"]
        lines.append(f"| {law} | {f['unknown']} | {f['fitted']:.3g} | "
                     f"{_len(f['sine_mean_abs_error_m'])} | {_len(f['paper']['static_error_m'])} "
                     f"/ {_len(min(s))} - {_len(max(s))} | "
                     f"{_len(f['paper']['max_abs_error_m'])} / {_len(min(m))} - "
                     f"{_len(max(m))} |")
    lines.append("")
    return lines
