"""From log to law: identify a simulated "unknown" single-rod bench, design desired
compensation on the identified model, compare its tracking with the law designed on the true
bench; writes the identification (bench.toml, report.md, fit.png) and a PNG of both errors.

Usage: python examples/bring_your_own_bench.py [OUT_DIR]   (default results/)

The "unknown" bench is the typical bench as a 63/40 mm-like single rod (area ratio 0.6) with
its bulk modulus, valve gain, null bias and friction off the datasheet values; the user knows
the drawing and the datasheet (``BenchParams.typical_bench(area_ratio=0.6)``), runs the
identification experiment with desired compensation designed on that nominal model, logs
t, u, y, p1, p2, and fits.
"""

import math
import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from ehservo import simulate  # noqa: E402
from ehservo.control import design_params  # noqa: E402
from ehservo.identify import experiment, fit  # noqa: E402
from ehservo.plant import BenchParams, SensorParams, natural_frequency  # noqa: E402
from ehservo.trajectories import Sine  # noqa: E402


def main(out_dir: Path) -> Path:
    known = BenchParams.typical_bench(area_ratio=0.6)  # drawing + datasheets
    true = known.replace(beta=1.2 * known.beta, R=0.85 * known.R,
                         null_bias=1.3 * known.null_bias, F_C=1.2 * known.F_C,
                         b=0.8 * known.b)  # what the bench really is (unknown to the user)
    sensors = SensorParams(y_noise=30e-6, p_acc=0.003)  # 3x the default noise
    plan = experiment(known, n_speeds=3, n_holds=3, chirp_time=8.0)
    print(plan.describe())
    run = simulate(plan, "desired_compensation", "ard", plant_params=true, seed=0,
                   model_params=design_params(known), sensor_params=sensors)
    log = {"t": run.t, "u": run.u, "y": run.y_meas, "p1": run.p1_meas, "p2": run.p2_meas}
    res = fit(log, known)
    res.write(out_dir / "identified")
    for k, v in res.estimates.items():
        lo, hi = res.intervals[k]
        print(f"{k:10s} true {getattr(true, k):.4g}  fitted {v:.4g}  95 % [{lo:.4g}, {hi:.4g}]")
    print(f"hydraulic frequency at 30 mm: true {natural_frequency(true, 0.03):.1f} Hz, "
          f"fitted {natural_frequency(res.params, 0.03):.1f} Hz")
    sine = Sine(0.05, 0.5, phase=-math.pi / 2, duration=6.0)
    fig, ax = plt.subplots(figsize=(9, 4))
    rms = {}
    for label, model in (("designed on the true bench", design_params(true)),
                         ("designed on the identified bench", design_params(res.params)),
                         ("designed on the datasheet values", design_params(known))):
        r = simulate(sine, "desired_compensation", "ard", plant_params=true, seed=1,
                     model_params=model)
        rms[label] = r.metrics["rms_error_m"]
        ax.plot(r.t, r.error * 1e6, lw=0.7, label=f"{label}: RMS {rms[label] * 1e6:.1f} um")
        print(f"sine on the true bench, {label:34s} RMS error {rms[label] * 1e6:6.2f} um")
    ratio = rms["designed on the identified bench"] / rms["designed on the true bench"]
    print(f"identified / true design: {ratio:.3f} (issue 19: within 1.2)")
    ax.set_xlabel("time [s]")
    ax.set_ylabel("tracking error [um]")
    ax.legend(fontsize=8)
    fig.tight_layout()
    out = out_dir / "bring_your_own_bench.png"
    fig.savefig(out, dpi=110)
    plt.close(fig)
    print(f"wrote {out} and {out_dir / 'identified'}")
    return out


if __name__ == "__main__":
    out = Path(sys.argv[1]) if len(sys.argv) > 1 else Path("results")
    out.mkdir(parents=True, exist_ok=True)
    main(out)
