"""Installing as users expect: optional parts name their extra; the README lists every extra."""

from __future__ import annotations

import subprocess
import sys
import tomllib

from tests.conftest import ROOT


def test_viz_without_matplotlib_names_its_extra() -> None:
    code = ("import sys\nsys.modules['matplotlib'] = None\n"
            "try:\n    from milp_opacity import viz\n"
            "except ImportError as exc:\n    print(type(exc).__name__, exc.name, exc)\n")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120, cwd=ROOT)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert proc.stdout.startswith("ImportError matplotlib ") and "milp_opacity[viz]" in proc.stdout, proc.stdout
    assert "Traceback" not in proc.stderr


def test_the_readme_names_every_extra_and_the_plain_install() -> None:
    extras = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["optional-dependencies"]
    setup = (ROOT / "README.md").read_text().split("## Set-up", 1)[1].split("\n## ", 1)[0]
    assert "`pip install .`" in setup
    missing = [e for e in extras if f"| `{e}` |" not in setup]
    assert not missing, f"README.md's Set-up does not list the extras {missing}"


def test_the_progress_bar_library_is_a_dependency() -> None:
    """The CLI's live bar uses tqdm: a plain install must bring it."""
    deps = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["dependencies"]
    assert any(d.startswith("tqdm") for d in deps)
