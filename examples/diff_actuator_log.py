"""Differentiate a measured actuator position log with ``ehservo diff`` (quantised ADC counts).

Runs two commands on the first 600 rows of a real log (``examples/data/``, MIT licence; or on
a file given with ``--input``) and writes into OUT_DIR (first argument, else the environment
variable ``EHSERVO_OUT``, else ``results/``):

- ``actuator_diff.csv`` / ``actuator_diff.png``: the default method's position, velocity
  [counts/s] and acceleration [counts/s^2] estimates;
- ``actuator_compare.csv`` / ``actuator_compare.png`` and a table on the terminal: every
  registered method against a zero-phase Savitzky-Golay reference.

The sampling period of these logs is not documented: 1 ms (1 kHz) is assumed. It only scales
the results (velocity by 1/dt, acceleration by 1/dt^2), not their shape.

Usage::

    python examples/diff_actuator_log.py [OUT_DIR] [--input LOG.txt]
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path

from ehservo.cli import main

HERE = Path(__file__).resolve().parent
FIXTURE = HERE / "data" / "actuator_act1_base_first600.txt"
DT = 1e-3  # s, assumed (not documented)


def run(out_dir: Path, log: Path = FIXTURE) -> list[Path]:
    """Run ``ehservo diff`` twice on ``log`` and return the files written in ``out_dir``."""
    out_dir.mkdir(parents=True, exist_ok=True)
    common = ["diff", str(log), "--column", "Angle", "--dt", str(DT), "--unit", "counts", "--force"]
    outs = []
    for stem, extra in (("actuator_diff", []), ("actuator_compare", ["--compare"])):
        csv, png = out_dir / f"{stem}.csv", out_dir / f"{stem}.png"
        main(
            [*common, *extra, "--out", str(csv), "--plot", str(png)],
            prog_name="ehservo",
            standalone_mode=False,
        )
        outs += [csv, png]
    return outs


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument(
        "out_dir", nargs="?", type=Path, default=Path(os.environ.get("EHSERVO_OUT", "results"))
    )
    ap.add_argument("--input", type=Path, default=FIXTURE, help="tab-separated actuator log")
    args = ap.parse_args()
    for p in run(args.out_dir, args.input):
        print(p)
