"""The random-suite cases of a test module, diagnosed up front on every core.

Each case (seed, hidden effects, robot) is independent and deterministic, and diagnosing one takes
seconds to tens of seconds, so a module's cases run in worker processes (spawned: no forked torch
or BLAS state), one per core, before its first test; the tests then assert on the results. Only
the cases of the collected tests are computed. ``DELAN_TEST_WORKERS=1`` (or one core) computes
them in the test process itself.
"""

from __future__ import annotations

import multiprocessing
import os
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor
from functools import partial
from typing import Any

import pytest

from delan_ros.diagnose import diagnose
from delan_ros.robot import load_robot

from . import randomsuite

Key = tuple[int, int | None, str | None]  # seed, hidden effects (None: random), robot (None: random)


def diagnosed(key: Key) -> tuple[Any, Any, dict]:
    """(case, diagnosis result, score row) of one random-suite case."""
    seed, size, robot = key
    case = randomsuite.make_case(seed, size, robot)
    rec = randomsuite.record(case)
    result = diagnose(load_robot(case.robot), rec.data)
    return case, result, randomsuite.score(case, rec, result)


def case_key(item: pytest.Item) -> Key | None:
    """The case a collected test asks for: its ``case`` mark, else its ``seed`` (``size``,
    ``robot``) parameters; None for a test without the ``diagnosed_case`` fixture."""
    if "diagnosed_case" not in getattr(item, "fixturenames", ()):
        return None
    mark = item.get_closest_marker("case")
    if mark is not None:
        return (int(mark.args[0]), mark.kwargs.get("size"), mark.kwargs.get("robot"))
    params = item.callspec.params  # type: ignore[attr-defined]
    return (int(params["seed"]), params.get("size"), params.get("robot"))


def diagnose_all(keys: list[Key]) -> dict[Key, Callable[[], tuple[Any, Any, dict]]]:
    """Every case of ``keys`` diagnosed on up to one worker per core (inline with one: each when
    its test asks); per case, what gives its result or raises its error in the test that asks."""
    workers = min(len(keys), os.cpu_count() or 1, int(os.environ.get("DELAN_TEST_WORKERS", "2")))
    if workers <= 1:
        return {key: partial(diagnosed, key) for key in keys}
    with ProcessPoolExecutor(workers, mp_context=multiprocessing.get_context("spawn")) as pool:
        futures = {key: pool.submit(diagnosed, key) for key in keys}
    return {key: future.result for key, future in futures.items()}


def module_cases(request: pytest.FixtureRequest) -> dict[Key, Callable[[], tuple[Any, Any, dict]]]:
    """The cases of the collected tests of ``request``'s module (a module-scoped fixture's body)."""
    keys = [case_key(item) for item in request.session.items
            if getattr(item, "module", None) is request.module]
    return diagnose_all(list(dict.fromkeys(k for k in keys if k is not None)))
