"""The documentation site (docs/, mkdocs.yml): its commands and code run, its API pages render
numpydoc docstrings with one parameter per entry.

The site itself is built with ``mkdocs build --strict`` in ``.ci/run``.
"""

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"
TUTORIALS = sorted((DOCS / "tutorials").glob("*.md"))
PACKAGES = ["differentiators", "plant", "control", "simulation", "trajectories", "io",
            "experiments", "analysis", "sweep", "identify", "export"]


def _blocks(path, lang=""):
    """Contents of the fenced code blocks of a Markdown file whose info string is ``lang``."""
    blocks, current, info = [], None, None
    for line in path.read_text().splitlines():
        if current is None and line.startswith("```"):
            current, info = [], line[3:].strip()
        elif current is not None and line.startswith("```"):
            if info == lang:
                blocks.append("\n".join(current))
            current = None
        elif current is not None:
            current.append(line)
    return blocks


@pytest.fixture
def in_tmp(tmp_path, monkeypatch):
    """Run from a temporary folder that sees the repository's examples/ through a symlink."""
    (tmp_path / "examples").symlink_to(ROOT / "examples")
    monkeypatch.chdir(tmp_path)
    return tmp_path


def test_getting_started_has_the_readme_quickstart_commands():
    readme = [b for b in _blocks(ROOT / "README.md") if "python3 -m venv" in b]
    page = _blocks(DOCS / "getting-started.md")
    assert len(readme) == 2
    for cmd in readme:
        assert cmd in page


def test_every_page_is_in_the_nav():
    nav = (ROOT / "mkdocs.yml").read_text()
    for page in DOCS.rglob("*.md"):
        assert str(page.relative_to(DOCS)) in nav, page
    import importlib

    for pkg in PACKAGES:
        page = (DOCS / "api" / f"{pkg}.md").read_text()
        assert f"::: ehservo.{pkg}" in page
        mod = importlib.import_module(f"ehservo.{pkg}")
        for name in getattr(mod, "__all__", []):
            # a function named like its submodule is hidden from the package's listing
            # (the docs tool sees the submodule): it must be listed by its full path
            if (ROOT / "src" / "ehservo" / pkg / f"{name}.py").exists():
                assert f"::: ehservo.{pkg}.{name}.{name}" in page, (pkg, name)


#: info strings of the fenced blocks that are shell commands (run by bash, in order)
SHELL = ("", "sh", "bash", "shell")
#: the README's Quickstart blocks on the getting-started page: they make a venv and install,
#: which the test suite's own environment already is (tests/test_readme.py checks them)
QUICKSTART = "python3 -m venv"


def _page_script(page):
    """(shell script, python script) of a page: its shell blocks and its python blocks, each
    in the page's order, exactly as written (the python blocks form one script, as a reader
    who pastes them into a file runs them)."""
    shell = [b for lang in SHELL for b in _blocks(page, lang) if not b.startswith(QUICKSTART)]
    order = {b: page.read_text().index(b) for b in shell}
    shell.sort(key=order.__getitem__)
    return "\n".join(["set -euo pipefail", *shell]) if shell else "", \
        "\n\n".join(_blocks(page, "python"))


def _env():
    """The environment of the test run, with its interpreter's scripts (``ehservo``) first
    on PATH and the package importable from the sources under test."""
    env = dict(os.environ)
    env["PATH"] = os.pathsep.join([str(Path(sys.executable).parent), env.get("PATH", "")])
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT / "src"), env.get("PYTHONPATH", "")])
    env["MPLBACKEND"] = "Agg"
    return env


def _run(args, cwd, what):
    r = subprocess.run(args, cwd=cwd, env=_env(), capture_output=True, text=True,
                       stdin=subprocess.DEVNULL, timeout=900)
    assert r.returncode == 0, f"{what} failed ({r.returncode}):\n{r.stdout[-3000:]}\n" \
                              f"{r.stderr[-3000:]}"


@pytest.mark.parametrize("page", [DOCS / "getting-started.md", DOCS / "adaptive-robust.md",
                                  *TUTORIALS], ids=lambda p: p.stem)
def test_page_runs_as_written(page, in_tmp):
    """The page's shell blocks run with bash in a temporary folder (which sees the
    repository's examples/), then its python blocks run as one script file there, with
    ``python page.py``: no main guard added, nothing skipped, no option appended."""
    shell, code = _page_script(page)
    if shell:
        (in_tmp / f"{page.stem}.sh").write_text(shell + "\n")
        _run(["bash", f"{page.stem}.sh"], in_tmp, f"{page.name}: shell blocks")
        for out in re.findall(r"--(?:out|plot) (\S+)", shell):
            assert (in_tmp / out).exists(), f"{page.name}: wrote no {out}"
    if code:
        (in_tmp / f"{page.stem}.py").write_text(code + "\n")
        _run([sys.executable, f"{page.stem}.py"], in_tmp, f"{page.name}: python blocks")


def _docstring_problems():
    griffe = pytest.importorskip("griffe")
    loader = griffe.GriffeLoader(search_paths=[str(ROOT / "src")], docstring_parser="numpy")
    pkg = loader.load("ehservo")
    loader.resolve_aliases(implicit=False, external=False)
    problems = []

    def check(obj, where):
        if obj.docstring is None:
            return
        sig = None
        target = obj.members.get("__init__") if obj.is_class else obj
        if target is not None and target.is_function:
            sig = {p.name for p in target.parameters}
        for sec in obj.docstring.parse("numpy", warn_unknown_params=False):
            if sec.kind.value not in ("parameters", "other parameters", "attributes"):
                continue
            for p in sec.value:
                ann = "" if p.annotation is None else str(p.annotation)
                if "," in p.name:
                    problems.append(f"{where}: entry {p.name!r} names several parameters")
                elif sig is not None and sec.kind.value == "parameters" \
                        and p.name.lstrip("*") not in sig:
                    problems.append(f"{where}: {p.name!r} is not in the signature")
                if re.search(r"[.;]\s|, [a-z]+ [a-z]", ann):
                    problems.append(f"{where}: entry {p.name!r} has text in its type: {ann!r}")
                if not p.description.strip():
                    problems.append(f"{where}: entry {p.name!r} has no description")

    for name in PACKAGES:
        mod = pkg.members[name]
        for member in (mod.exports if mod.exports is not None else list(mod.members)):
            obj = mod.members[member]
            obj = obj.final_target if obj.is_alias else obj
            if obj.is_module and member in obj.members:  # a function named like its module
                obj = obj.members[member]
            check(obj, f"ehservo.{name}.{member} ({obj.relative_filepath}:{obj.lineno})")
            if obj.is_class:
                for mname, m in obj.members.items():
                    if not m.is_alias and (not mname.startswith("_") or mname == "__call__"):
                        check(m, f"ehservo.{name}.{member}.{mname} ({m.relative_filepath})")
    return problems


def test_public_docstrings_have_one_parameter_per_entry():
    problems = _docstring_problems()
    assert not problems, "\n".join(problems)


if __name__ == "__main__":  # python tests/test_docs.py: list the docstring problems
    os.chdir(ROOT)
    print("\n".join(_docstring_problems()) or "no problems")


#: the errata issue 9 asks the page "The paper, corrected" to cover: a heading fragment each
ERRATA = ["Eq. (17)", "Eq. (8)", "Eqs. (7) and (13)", "Eq. (22)", "330 mm", "0.15 %", "Eq. (5)"]


def _errata_test_refs(text):
    """``(file, test)`` of every ``tests/...py::name`` reference on the page; a bare
    ``::name`` refers to the file named last before it."""
    refs, last = [], None
    for m in re.finditer(r"`(tests/[\w/]+\.py)?(?:::(\w+))?`", text):
        last = m.group(1) or last
        if m.group(2):
            refs.append((last, m.group(2)))
    return refs


def test_errata_page_covers_each_erratum_with_a_derivation_and_a_test():
    text = (DOCS / "paper-corrected.md").read_text()
    sections = re.split(r"^## ", text, flags=re.M)[1:]
    for erratum in ERRATA:
        sec = [s for s in sections if erratum in s.splitlines()[0]]
        assert len(sec) == 1, f"no section headed {erratum!r} on the errata page"
        assert "**Tests.**" in sec[0], f"section {erratum!r} names no test"
        refs = _errata_test_refs(sec[0].split("**Tests.**", 1)[1])
        assert any(f == "tests/test_errata.py" for f, _ in refs), erratum


def test_every_test_named_on_the_errata_page_exists():
    refs = _errata_test_refs((DOCS / "paper-corrected.md").read_text())
    assert len(refs) >= 10
    for path, name in refs:
        assert path is not None, name
        source = (ROOT / path).read_text()
        assert re.search(rf"^def {name}\(", source, flags=re.M), f"{path}::{name} not found"
