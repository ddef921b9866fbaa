"""The README's Quickstart and the CI script agree (CI must run the README's test command)."""

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_ci_runs_the_readme_test_command():
    blocks = re.findall(r"```\n(.*?)\n```", (ROOT / "README.md").read_text(), re.S)
    test_cmd = next(b for b in blocks if "pytest" in b).strip()
    ci = [ln for ln in (ROOT / ".ci" / "run").read_text().splitlines()
          if ln and not ln.startswith("#")]
    assert test_cmd in ci


def test_readme_main_job_is_the_paper_reproduction():
    text = (ROOT / "README.md").read_text()
    assert "pip install -e . && ehservo paper" in text
