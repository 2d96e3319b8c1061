"""The README's Python example runs as written, and its set-up commands are the ones CI uses."""

from __future__ import annotations

import os
import re
from pathlib import Path

from tests.conftest import ROOT


def _python_blocks(text: str) -> list[str]:
    return re.findall(r"```python\n(.*?)```", text, flags=re.S)


def test_readme_api_example_runs(tmp_path: Path) -> None:
    blocks = _python_blocks((ROOT / "README.md").read_text())
    assert blocks, "the README has no Python example"
    (tmp_path / "models").symlink_to(ROOT / "models")
    cwd = os.getcwd()
    os.chdir(tmp_path)
    try:
        for code in blocks:
            exec(compile(code, "README.md", "exec"), {"__name__": "__readme__"})
    finally:
        os.chdir(cwd)
    assert (tmp_path / "result.json").exists()


def test_ci_runs_the_readme_test_command() -> None:
    readme = (ROOT / "README.md").read_text()
    setup = readme.split("## Set-up", 1)[1].split("\n## ", 1)[0]
    ci = (ROOT / ".ci" / "run").read_text()
    cmd = re.search(r'^TEST_CMD="(.*?)"', ci, flags=re.M)
    assert cmd and cmd.group(1) in setup.splitlines()


def _tracked_text_files() -> list[Path]:
    import subprocess

    names = subprocess.run(["git", "ls-files"], cwd=ROOT, capture_output=True, text=True, check=True).stdout.split()
    out = []
    for n in names:
        p = ROOT / n
        if p.suffix in (".md", ".py", ".ipynb", ".yaml", ".yml", ".toml", ".cff", ".txt") and p.is_file():
            out.append(p)
    return out


def test_the_repository_stands_alone() -> None:
    """No pointer to the project's private design notes: docs/semantics.md is the contract users read."""
    banned = ["SPEC" + ".md", "SPEC" + " §", "shared/" + "SPEC", "the " + "SPEC"]
    hits = [f"{p.relative_to(ROOT)}: {b!r}" for p in _tracked_text_files() for b in banned if b in p.read_text()]
    assert not hits, hits


def test_license_and_citation() -> None:
    import tomllib

    import yaml

    import milp_opacity

    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    assert project["license"] == "MIT" and project["license-files"] == ["LICENSE"]  # SPDX (setuptools >= 77)
    assert (ROOT / "LICENSE").read_text().startswith("MIT License")
    cff = yaml.safe_load((ROOT / "CITATION.cff").read_text())
    assert cff["cff-version"] == "1.2.0" and cff["license"] == "MIT" and cff["version"] == milp_opacity.__version__
    paper = cff["references"][0]
    assert paper["title"].startswith("Optimal Path Planning With Opacity-Preserving Temporal Logic")
    assert [a["family-names"] for a in paper["authors"]] == ["Zheng", "Lai", "Lan", "Yu"]
