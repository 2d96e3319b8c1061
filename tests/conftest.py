"""Shared fixtures: the golden case study and paths."""

from __future__ import annotations

from pathlib import Path

import pytest

import milp_opacity as mo

ROOT = Path(__file__).resolve().parent.parent
MODELS = ROOT / "models"


@pytest.fixture(scope="session")
def case_study() -> mo.Instance:
    return mo.load_instance(MODELS / "case_study.yaml")
