"""The README's Quickstart: exactly two set-up commands, CI runs the test one as written, and
the main-job one installs the package and runs the paper reproduction."""

import re
import shlex
from pathlib import Path

from ehservo.cli import main

ROOT = Path(__file__).resolve().parents[1]


def _quickstart():
    """The README's fenced blocks that set up a fresh venv: (main job, tests)."""
    blocks = re.findall(r"```\n(.*?)\n```", (ROOT / "README.md").read_text(), re.S)
    setup = [b.strip() for b in blocks if b.startswith("python3 -m venv")]
    assert len(setup) == 2, setup
    return setup


def test_ci_runs_the_readme_test_command():
    test_cmd = _quickstart()[1]
    assert "pytest" in test_cmd
    ci = [ln.strip() for ln in (ROOT / ".ci" / "run").read_text().splitlines()
          if ln.strip() and not ln.lstrip().startswith("#")]
    assert test_cmd in ci


def test_readme_main_job_is_the_paper_reproduction():
    """The last step of the main-job command resolves, through the CLI's own parser, to the
    paper-reproduction command (the one tests/experiments/test_paper_command.py runs); the steps
    before it install the package without the test extra (the main job needs only the core
    install)."""
    from ehservo.cli.paper import paper

    steps = [shlex.split(s) for s in _quickstart()[0].split("&&")]
    install = next(s for s in steps if s[:2] == ["pip", "install"])
    assert install[2:] == ["-e", "."]
    last = steps[-1]
    assert last[0] == "ehservo"
    cmd = main.get_command(None, last[1])
    assert cmd is not None, last
    assert cmd is paper
