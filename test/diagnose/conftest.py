"""Fixtures of the diagnosis tests: random-suite cases diagnosed up front (case_pool.py)."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import pytest

from .case_pool import Key, case_key, module_cases


@pytest.fixture(scope="module")
def module_diagnoses(request: pytest.FixtureRequest) -> dict[Key, Callable[[], tuple[Any, Any, dict]]]:
    """Every case the module's collected tests ask for, diagnosed on every core."""
    return module_cases(request)


@pytest.fixture
def diagnosed_case(request: pytest.FixtureRequest, module_diagnoses: dict) -> tuple[Any, Any, dict]:
    """(case, result, score row) of this test's case (its ``case`` mark or seed parameters)."""
    return module_diagnoses[case_key(request.node)]()
