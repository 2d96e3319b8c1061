"""Writing a model to a file other solvers read (option ``write_model``): LP or MPS, with a header.

For comparing solvers outside the package the exported model must be one whose optimum *is* the
answer (docs/formulation.md, "Exported models"); the caller says in ``header`` what it is and how its
objective maps to ``J_ρ``, ``P`` and the prefix cost.  The format follows the suffix: ``.mps`` writes free
MPS (through HiGHS's writer; GLPK reads it with ``--freemps``, CBC and HiGHS directly), anything else
CPLEX LP with symbolic names (every solver's ``--lp``/LP reader).  Written atomically; a bad path is caught before any solving
(:func:`check_model_path`).
"""

from __future__ import annotations

import tempfile
from pathlib import Path
from typing import Any

from milp_opacity.errors import OptionError
from milp_opacity.outputs import atomic_write, output_problem


def check_model_path(path: str | None) -> None:
    """Fail before solving when ``write_model`` cannot be written (an option error, exit 2 on the CLI)."""
    if path is None:
        return
    p = Path(path)
    why = output_problem(p)  # a directory, a FIFO or /dev/null is never replaced by the model
    if why:
        raise OptionError(f"write_model={path!r}: {why}")
    if p.suffix.lower() not in (".lp", ".mps"):
        raise OptionError(f"write_model={path!r}: the file name must end in .lp (CPLEX LP) or .mps (MPS)")


def write_model_file(model: Any, path: str, header: str) -> None:
    """Write ``model`` to ``path`` (LP or MPS by suffix) with ``header`` as comment lines, atomically."""
    p = Path(path)
    mps = p.suffix.lower() == ".mps"
    with tempfile.TemporaryDirectory(prefix="milp_opacity_model_") as tmp:
        raw = Path(tmp) / "model.lp"
        model.write(str(raw), io_options={"symbolic_solver_labels": True})
        if mps:  # Pyomo's MPS lists bounds of unused columns, which CBC rejects: HiGHS writes a clean free MPS
            import highspy

            h = highspy.Highs()
            h.setOptionValue("output_flag", False)
            h.readModel(str(raw))
            raw = Path(tmp) / "model.mps"
            h.writeModel(str(raw))
        body = raw.read_text()
    mark = "*" if mps else "\\"
    lines = [f"{mark} {line}" for line in _wrap(header)]
    atomic_write(p, "\n".join(lines) + "\n" + body, what=f"write_model={path!r}", error=OptionError)


def model_size(m: Any) -> dict[str, int]:
    """Active variables by type and constraints: what a solver sees."""
    import pyomo.environ as pyo

    nb = ni = nc = 0
    for v in m.component_data_objects(pyo.Var, active=True):
        if v.fixed:
            continue
        if v.is_binary():
            nb += 1
        elif v.is_integer():
            ni += 1
        else:
            nc += 1
    ncons = sum(1 for _ in m.component_data_objects(pyo.Constraint, active=True))
    return {"binary_vars": nb, "integer_vars": ni, "continuous_vars": nc, "constraints": ncons}


def _wrap(text: str, width: int = 76) -> list[str]:
    out, line = [], ""
    for word in text.split():
        if line and len(line) + 1 + len(word) > width:
            out.append(line)
            line = word
        else:
            line = f"{line} {word}".strip()
    return out + ([line] if line else [])
