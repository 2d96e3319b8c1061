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
