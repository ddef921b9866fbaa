"""Side studies printed in report.md: seed spread, controller gains, model mismatch.

They qualify the six headline runs: how much of a number is noise (seeds), how much the
backstepping result owes to the estimator (exact states vs the ARD vs ``auto``, the
self-tuning Kalman bank, for two backstepping gain sets and the desired-compensation law), and how
robust each law is to its model being 20 % off the bench.
"""

from __future__ import annotations

from dataclasses import replace

from ..control import Backstepping, DesiredCompensation, design_params
from ..simulation import simulate
from .paper import paper_trajectories

__all__ = ["run_studies", "MISMATCH_CASES", "GAIN_SETS", "LAWS", "STUDY_DIFFERENTIATORS"]

#: estimates fed to each gain set: the paper's ARD, the self-tuning Kalman bank (issue 11),
#: and the plant's true v and a (an oracle)
STUDY_DIFFERENTIATORS = ("ard", "auto", "exact")

#: the three control laws compared
LAWS = ("linear", "backstepping", "desired_compensation")

#: controller-model errors (plant unchanged)
MISMATCH_CASES = {
    "beta +20 %": lambda p: {"beta": 1.2 * p.beta},
    "beta -20 %": lambda p: {"beta": 0.8 * p.beta},
    "friction +20 %": lambda p: {"F_C": 1.2 * p.F_C, "F_S": 1.2 * p.F_S, "b": 1.2 * p.b},
    "friction -20 %": lambda p: {"F_C": 0.8 * p.F_C, "F_S": 0.8 * p.F_S, "b": 0.8 * p.b},
    "R +20 %": lambda p: {"R": 1.2 * p.R},
    "R -20 %": lambda p: {"R": 0.8 * p.R},
    "all +20 %": lambda p: {"beta": 1.2 * p.beta, "R": 1.2 * p.R, "F_C": 1.2 * p.F_C,
                            "F_S": 1.2 * p.F_S, "b": 1.2 * p.b},
}
#: backstepping gains compared (the default and a high-gain set)
GAIN_SETS = {"default (50, 700, 700)": (50.0, 700.0, 700.0),
             "high (30, 1000, 1000)": (30.0, 1000.0, 1000.0)}


def _row(m):
    return {k: m[k] for k in ("mean_abs_error_m", "max_abs_error_m", "static_error_m",
                              "u_total_variation_per_s", "diverged")}


def run_studies(plant, seed: int = 0, quick: bool = False, n_seeds: int = 5, *,
                sim=simulate) -> dict:
    """Run the side studies on ``plant`` (BenchParams); returns nested dicts of metrics.

    ``sim``: the function called for :func:`ehservo.simulate` (``ehservo paper``: a
    :class:`~ehservo.experiments._runs.RunCache`, runs shared with the other studies).
    """
    tr = paper_trajectories(quick)
    design = design_params(plant)
    out: dict = {"seeds": {}, "gains": {}, "mismatch": {}}
    seeds = range(seed, seed + n_seeds)
    for ctrl in LAWS:
        sm = [sim(tr["sine"], ctrl, "ard", seed=s, plant_params=plant).metrics for s in seeds]
        qm = [sim(tr["quintic"], ctrl, "ard", seed=s, plant_params=plant).metrics
              for s in seeds]
        out["seeds"][ctrl] = {
            "sine mean_abs_error_m": [m["mean_abs_error_m"] for m in sm],
            "quintic static_error_m": [m["static_error_m"] for m in qm],
            "quintic max_abs_error_m": [m["max_abs_error_m"] for m in qm],
        }
    laws = {name: Backstepping(*c, model=design) for name, c in GAIN_SETS.items()}
    dc = DesiredCompensation(model=design)
    laws[f"desired compensation ({dc.c1:g}, {dc.c2:g}, {dc.c3:g})"] = dc
    for name, law in laws.items():
        for diff in STUDY_DIFFERENTIATORS:
            row = _row(simulate(tr["sine"], law, diff, seed=seed, plant_params=plant).metrics)
            row["quintic static_error_m"] = simulate(
                tr["quintic"], law, diff, seed=seed, plant_params=plant).metrics["static_error_m"]
            out["gains"][f"{name}, {diff}"] = row
    out["auto_loop"] = auto_loop_study(plant, tr, laws)
    for case, ov in MISMATCH_CASES.items():
        model = replace(design, **ov(plant))
        for ctrl in LAWS:
            out["mismatch"][f"{ctrl}, {case}"] = _row(sim(
                tr["sine"], ctrl, "ard", seed=seed, plant_params=plant,
                model_params=model).metrics)
    return out


def auto_loop_study(plant, tr, laws) -> dict:
    """Which filters of the ``auto`` bank each gain set tolerates (issue 20).

    Each filter alone inside the loop linearised at rest at the sine's lowest, middle and
    highest positions (:func:`ehservo.analysis.loop_safe_members`), the filters
    :func:`ehservo.simulate` then keeps for ``"auto"``, and the largest pole modulus over the
    bank; per law name of ``laws``: ``n_kept``, ``n_bank``, ``radius_max``,
    ``radius_kept_max`` (dimensionless, per tick).
    """
    import numpy as np

    from ..analysis import loop_safe_members
    from ..differentiators import AutoKalman

    bank = AutoKalman(1e-3)
    y = tr["sine"].evaluate(np.linspace(0.0, tr["sine"].t_end, 2001))[0]
    y0s = sorted({float(y.min()), 0.5 * float(y.min() + y.max()), float(y.max())})
    out = {}
    for name, law in laws.items():
        kept, radii = loop_safe_members(law, bank, y0s, params=plant)
        out[name] = {"n_kept": len(kept), "n_bank": bank.bank_size,
                     "radius_max": float(radii.max()),
                     "radius_kept_max": float(radii[list(kept)].max()) if kept else None}
    return out
