"""metrics.json and report.md of the paper reproduction."""

from __future__ import annotations

import math
from dataclasses import asdict
from pathlib import Path

from ..fields import describe, settings_fields
from ..io.writers import dumps_strict
from ..plant import BenchParams

__all__ = ["param_sources", "write_metrics_json", "write_report", "COMPARISONS"]

#: (experiment ID, metric, paper value [SI], label) of every number the paper reports
COMPARISONS = (
    ("sine-linear-ard", "mean_abs_error_m", 0.85e-3, "sine, linear law, mean abs error"),
    ("sine-backstepping-ard", "mean_abs_error_m", 0.39e-3,
     "sine, backstepping, mean abs error"),
    ("quintic-linear-ard", "static_error_m", 80e-6, "polynomial, linear law, static error"),
    ("quintic-backstepping-ard", "static_error_m", 40e-6,
     "polynomial, backstepping, static error"),
    ("quintic-linear-ard", "max_abs_error_m", 0.94e-3,
     "polynomial, linear law, max dynamic error"),
    ("quintic-backstepping-ard", "max_abs_error_m", 0.38e-3,
     "polynomial, backstepping, max dynamic error"),
)

def param_sources(cls=BenchParams) -> dict:
    """Field name -> its declared description and unit (:func:`ehservo.fields.quantity`)."""
    return {info.name: describe(info, bounds=False) for info in settings_fields(cls)}


def _clean(v):
    if isinstance(v, float) and not math.isfinite(v):
        return None
    return v


def write_metrics_json(path: Path, metrics: dict, config: dict, studies: dict | None = None
                       ) -> dict:
    """Write ``{"experiments": {ID: metrics}, "paper": {...}, "config": {...}}`` (plus
    ``"studies"``: seed spread, gain sets, model mismatch, when given)."""
    paper: dict = {}
    for exp_id, metric, value, _ in COMPARISONS:
        paper.setdefault(exp_id, {})[metric] = value
    doc = {
        "experiments": {k: {m: _clean(v) for m, v in d.items()} for k, d in metrics.items()},
        "paper": paper,
        "config": config,
    }
    if studies is not None:
        doc["studies"] = studies
    Path(path).write_text(dumps_strict(doc, indent=2) + "\n")
    return doc


def _fmt(v, spec):
    """``format(v, spec)``, or ``"n/a"`` for None (a measure a diverged run does not have)."""
    return "n/a" if v is None else format(v, spec)


def _fmt_len(v):
    if v is None:
        return "n/a"
    if abs(v) < 1e-5:  # um-level errors keep a decimal: 0.8 um is not "1 um", 0.3 not "0 um"
        return f"{v * 1e6:.1f} um"
    return f"{v * 1e6:.0f} um" if abs(v) < 1e-4 else f"{v * 1e3:.3f} mm"


def band_cells(r: dict, *, median: bool = True) -> tuple:
    """(band, verdict) texts of one band entry of :func:`ehservo.experiments.band.run_bands`:
    ``"p5 - p95 (median)"`` (without the median if ``median`` is false) and
    ``"yes"``/``"no"``, or ``"n/a"`` for both when no run finished with a finite value (the
    band is then undefined, not outside)."""
    if not (r["n_ok"] and all(math.isfinite(r[k]) for k in ("p5", "median", "p95"))):
        return f"n/a (no finished run of {r['n_ok'] + r['n_bad']})", "n/a"
    band = f"{_fmt_len(r['p5'])} - {_fmt_len(r['p95'])}"
    return (f"{band} ({_fmt_len(r['median'])})" if median else band,
            "yes" if r["inside"] else "no")


def _ratio(a, b):
    if a is None or b is None or b == 0:
        return "n/a"
    return f"{a / b:.2f}"


def _studies_lines(st: dict) -> list:
    lines = ["## How solid are these numbers", "",
             "Spread over 5 noise seeds (min - max):", "",
             "| controller | sine mean abs error | quintic static error | quintic max error |",
             "|---|---|---|---|"]
    for ctrl, d in st["seeds"].items():
        cells = [f"{_fmt_len(min(v))} - {_fmt_len(max(v))}" for v in d.values()]
        lines.append(f"| {ctrl} | " + " | ".join(cells) + " |")
    lines += ["", "Backstepping gains (eq. (16) and desired compensation), fed by the ARD, by "
              "`auto` (the self-tuning bank of Kalman filters) or by the plant's true v and a "
              "(`exact`, an oracle no bench has), on the sine:", "",
              "| gains, estimates | mean abs error | max abs error | u_total_variation_per_s "
              "| diverged | quintic static error |", "|---|---|---|---|---|---|"]
    for k, m in st["gains"].items():
        lines.append(f"| {k} | {_fmt_len(m['mean_abs_error_m'])} | "
                     f"{_fmt_len(m['max_abs_error_m'])} | "
                     f"{_fmt(m['u_total_variation_per_s'], '.1f')} | "
                     f"{m['diverged']} | {_fmt_len(m['quintic static_error_m'])} |")
    lines += ["", "The controller's model 20 % off the bench (sine, ARD; the plant is the default "
              "bench):", "",
              "| controller, model error | mean abs error | max abs error | "
              "u_total_variation_per_s | diverged |", "|---|---|---|---|---|"]
    for k, m in st["mismatch"].items():
        lines.append(f"| {k} | {_fmt_len(m['mean_abs_error_m'])} | "
                     f"{_fmt_len(m['max_abs_error_m'])} | "
                     f"{_fmt(m['u_total_variation_per_s'], '.1f')} | "
                     f"{m['diverged']} |")
    sens = st.get("sensitivity")
    if sens:
        lines += ["", f"Error sensitivities at rest at {_fmt_len(sens['y0_m'])} "
                  "(`ehservo.analysis.error_sensitivity`, sampled 1 kHz loop; hold of the "
                  "polynomial run from 0.5 s after the move):", "",
                  "| law | DC e/n_v [m per m/s] | DC e/n_a [m per m/s^2] | largest pole "
                  "radius | hold RMS simulated | hold RMS predicted | predicted from n_v |",
                  "|---|---|---|---|---|---|---|"]
        for law, r in sens["laws"].items():
            lines.append(
                f"| {law} | {r['dc_n_v_m_per_m_s']:.3g} | {r['dc_n_a_m_per_m_s2']:.3g} | "
                f"{r['max_pole_radius']:.4f} | {_fmt_len(r.get('hold_rms_simulated_m'))} | "
                f"{_fmt_len(r.get('hold_rms_predicted_m'))} | "
                f"{_fmt_len(r.get('hold_rms_predicted_from_n_v_m'))} |")
    return lines + [""]


def _run_lines(config: dict) -> list:
    out = []
    for k, v in config.items():
        if isinstance(v, dict) and "controller_repr" in v:
            out.append(f"- `{k}`: {v['controller_repr']}; differentiator {v['differentiator']}; "
                       f"{v['trajectory']}; {v['duration_s']:g} s, seed {v['seed']}, "
                       f"dt {v['dt_s'] * 1e3:g} ms, {v['n_sub']} RK4 sub-steps"
                       + (", one-sample delay" if v.get("delay") else ""))
        elif k == "simulation_seconds":
            out.append(f"- wall-clock time of the simulations: {v:g} s")
        elif k.endswith("_m") and isinstance(v, float):
            out.append(f"- `{k}`: {_fmt_len(v)}")
        elif k not in ("command", "trajectories"):
            out.append(f"- `{k}`: {v}")
    return out


def write_report(path: Path, metrics: dict, plant: BenchParams, config: dict,
                 discussion: str, figures: list, studies: dict | None = None,
                 extra_sections: list | None = None, bands: dict | None = None) -> None:
    """Write report.md: comparison table, controller ratios, chattering, parameters;
    ``extra_sections``: markdown lines appended (e.g. the bands of
    :mod:`ehservo.experiments.band`); ``bands``: the result of
    :func:`ehservo.experiments.band.run_bands`, whose 5th-95th percentile and verdict become
    two more columns of the comparison table (one row per paper number)."""
    lines = ["# ehservo: the paper's section 5 in simulation", ""]
    lines += [f"Command: `{config.get('command', 'ehservo paper')}`; seed {config.get('seed')}; "
              f"{'quick (shortened) runs' if config.get('quick') else 'full-length runs'}.",
              ""]
    by_id = {(r["id"], r["metric"]): r for r in (bands or {}).get("bands", [])}
    lines += ["## Our numbers beside the paper's", ""]
    if by_id:
        lines += [f"Band: 5th-95th percentile (median) over the finished runs of "
                  f"{bands['runs']} Monte Carlo draws of the bench's uncertainty (section "
                  "'The paper's numbers against a band' lists it and the runs that did not "
                  "finish); inside: whether the paper's value falls in the band.", "",
                  "| quantity | paper | simulation | band p5 - p95 (median) | paper inside? |",
                  "|---|---|---|---|---|"]
    else:
        lines += ["| quantity | paper | simulation |", "|---|---|---|"]
    for exp_id, metric, value, label in COMPARISONS:
        ours = metrics.get(exp_id, {}).get(metric)
        row = f"| {label} (`{exp_id}`, `{metric}`) | {_fmt_len(value)} | {_fmt_len(ours)} |"
        if by_id:
            r = by_id.get((exp_id, metric))
            cells = band_cells(r) if r else ("-", "-")
            row += f" {cells[0]} | {cells[1]} |"
        lines.append(row)
    lines += ["", "Ratio linear / backstepping (the paper: about 2):", "",
              "| quantity | paper | simulation |", "|---|---|---|"]
    for (ea, m, va, la), (eb, _, vb, _) in zip(COMPARISONS[0::2], COMPARISONS[1::2],
                                               strict=True):
        ours = _ratio(metrics.get(ea, {}).get(m), metrics.get(eb, {}).get(m))
        lines.append(f"| {la.split(',')[0]}, `{m}` | {va / vb:.2f} | {ours} |")
    lines += ["", "## Chattering: the control input with the ARD and with the classic scheme",
              "", "`u_total_variation_per_s` = sum |u[k] - u[k-1]| / duration [1/s]; "
              "`acc_rms_error` = RMS of the acceleration estimate's error [m/s^2].", "",
              "| experiment | u_total_variation_per_s | u_rms | vel_rms_error [m/s] | "
              "acc_rms_error [m/s^2] | mean_abs_error | diverged |",
              "|---|---|---|---|---|---|---|"]
    for exp_id, m in metrics.items():
        lines.append(
            f"| `{exp_id}` | {_fmt(m['u_total_variation_per_s'], '.1f')} | "
            f"{_fmt(m['u_rms'], '.3f')} | "
            f"{_fmt(m['vel_rms_error'], '.2e')} | {_fmt(m['acc_rms_error'], '.2e')} | "
            f"{_fmt_len(m['mean_abs_error_m'])} | {m['diverged']} |")
    if studies is not None:
        lines += [""] + _studies_lines(studies)
    lines += ["", "## Discussion", "", discussion.strip(), ""]
    lines += ["## Parameters of the simulated bench", "",
              "| parameter | value (SI) | unit and source |", "|---|---|---|"]
    src = param_sources()
    for name, val in asdict(plant).items():
        lines.append(f"| `{name}` | {val:.6g} | {src.get(name, '')} |")
    lines += ["", "Trajectories (our choices where the paper is silent or misprinted):", ""]
    for name, d in config.get("trajectories", {}).items():
        lines.append(f"- {name}: " + ", ".join(f"`{k}` = {v}" for k, v in d.items()))
    lines += ["", "Controllers and differentiators of each run:", ""] + _run_lines(config)
    lines += ["", "## Figures", ""] + [f"- `figures/{Path(f).name}`" for f in figures] + [""]
    lines += extra_sections or []
    Path(path).write_text("\n".join(lines))
