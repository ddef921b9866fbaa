"""Differentiate a bench-like noisy position with the ARD and the classic scheme; write a PNG.

Usage: python examples/differentiate_sine.py [OUT_DIR]   (default results/)

The position is a 100 mm, 0.5 Hz sine sampled at 1 kHz with +-10 um uniform noise and 5 um
quantisation (a 16-bit ADC over the paper's 330 mm LVDT range).
"""

import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from ehservo import differentiate  # noqa: E402
from ehservo.differentiators.testing import measure, rms_errors, sine  # noqa: E402


def main(out_dir: Path) -> Path:
    dt = 1e-3
    sig = sine(0.1, 0.5, duration=6.0, dt=dt)
    x = measure(sig.y, np.random.default_rng(0))
    # classic scheme drawn first (behind), the ARD on top
    est = {"central difference, eq. (23)": differentiate(x, dt, method="central"),
           "ARD": differentiate(x, dt, method="ard")}
    fig, axes = plt.subplots(2, 1, figsize=(9, 6), sharex=True)
    for name, z in est.items():
        e = rms_errors(z, sig)
        print(f"{name:30s} velocity RMS error {e[1] * 1e3:8.3f} mm/s, "
              f"acceleration RMS error {e[2] * 1e3:9.1f} mm/s^2")
        style = {"lw": 0.7, "label": name, "alpha": 0.5 if name != "ARD" else 1.0}
        axes[0].plot(sig.t, z[:, 1] * 1e3, **style)
        axes[1].plot(sig.t, z[:, 2] * 1e3, **style)
    axes[0].plot(sig.t, sig.v * 1e3, "k--", lw=1, label="true")
    axes[1].plot(sig.t, sig.a * 1e3, "k--", lw=1, label="true")
    axes[0].set_ylabel("velocity [mm/s]")
    axes[1].set_ylabel("acceleration [mm/s$^2$]")
    axes[1].set_ylim(-3000, 3000)
    axes[1].set_xlabel("time [s]")
    axes[0].legend(loc="upper right", fontsize=8)
    fig.suptitle("100 mm, 0.5 Hz sine, +-10 um noise, 5 um quantisation, 1 kHz")
    out_dir.mkdir(parents=True, exist_ok=True)
    path = out_dir / "differentiate_sine.png"
    fig.savefig(path, dpi=120)
    plt.close(fig)
    print(f"wrote {path}")
    return path


if __name__ == "__main__":
    main(Path(sys.argv[1]) if len(sys.argv) > 1 else Path("results"))
