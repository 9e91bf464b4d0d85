"""Fixtures of the diagnosis tests: random-suite cases diagnosed in the background (case_pool.py)."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import pytest

from .case_pool import CasePool, Diagnosed, case_key

HERE = Path(__file__).resolve().parent


@pytest.fixture(scope="session")
def case_pool(request: pytest.FixtureRequest) -> Iterator[CasePool]:
    """Every case the collected diagnosis tests ask for, started with the first of them."""
    pool = CasePool(item for item in request.session.items if HERE in Path(str(item.path)).parents)
    yield pool
    pool.close()


@pytest.fixture(autouse=True, scope="module")
def _start_cases(case_pool: CasePool) -> None:
    """The cases start computing when the first diagnosis module does (not at its own tests)."""


@pytest.fixture
def diagnosed_case(request: pytest.FixtureRequest, case_pool: CasePool) -> Diagnosed:
    """(case, result, score row) of this test's case (its ``case`` mark or seed parameters)."""
    key = case_key(request.node)
    assert key is not None
    return case_pool.result(key)
