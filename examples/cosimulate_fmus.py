"""Co-simulate a controller FMU and a plant FMU in FMPy and compare with simulate().

Usage: python examples/cosimulate_fmus.py [OUT_DIR]   (default results/)

Exports the backstepping law (16) and the desired-compensation law, each with the ARD
inside, and the bench plant as FMI 3.0 co-simulation FMUs (OUT_DIR/fmus/), couples each law
with the plant at 1 ms (ehservo.export.cosimulate: the sensors of simulate(), the same
seeded noise) on the paper's sine and quintic, and plots the tracking errors over
simulate()'s (OUT_DIR/cosimulate_fmus.png). Needs FMPy and a C compiler.
"""

import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from ehservo import simulate  # noqa: E402
from ehservo.experiments.paper import paper_trajectories  # noqa: E402
from ehservo.export import cosimulate, export_fmu  # noqa: E402


def main(out_dir: Path) -> Path:
    out_dir.mkdir(parents=True, exist_ok=True)
    fmus = out_dir / "fmus"
    plant = export_fmu(fmus, plant=True, force=True)
    trajs = paper_trajectories(quick=True)
    fig, axes = plt.subplots(2, 2, figsize=(11, 6), sharex="col")
    for j, law in enumerate(("backstepping", "desired_compensation")):
        ctrl = export_fmu(fmus, controller=law, method="ard", force=True)
        for i, (name, tr) in enumerate(trajs.items()):
            run = cosimulate(ctrl.path, plant.path, tr, seed=1)
            ref = simulate(tr, law, "ard", seed=1)
            dy = np.abs(run["y"] - ref.y).max()
            print(f"{law:22s} {name:8s}: max |y_cosim - y_simulate| = {dy:.3g} m, "
                  f"max tracking error {np.abs(ref.y - ref.y_ref)[ref.t >= 1.0].max():.3g} m")
            ax = axes[j, i]
            ax.plot(ref.t, (ref.y - ref.y_ref) * 1e3, lw=2.5, alpha=0.4, label="simulate()")
            ax.plot(run["t"], (run["y"] - run["y_ref"]) * 1e3, lw=0.8,
                    label="controller FMU + plant FMU")
            ax.set_title(f"{law}, {name} (max |difference| {dy:.2g} m)", fontsize=9)
            ax.set_ylabel("tracking error [mm]")
            ax.legend(loc="upper right", fontsize=8)
    for ax in axes[-1]:
        ax.set_xlabel("time [s]")
    fig.suptitle("FMI 3.0 co-simulation in FMPy vs simulate(), 1 kHz, ARD inside the law")
    path = out_dir / "cosimulate_fmus.png"
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    print(f"wrote {path} and {fmus}/")
    return path


if __name__ == "__main__":
    main(Path(sys.argv[1]) if len(sys.argv) > 1 else Path("results"))
