"""The random-suite cases of the diagnosis tests, diagnosed in the background on every core.

Each case (seed, hidden effects, robot) is independent and deterministic, and diagnosing one takes
seconds to tens of seconds. So when the first diagnosis test starts, every case the collected
tests ask for is handed to worker processes (spawned: no forked torch or BLAS state), one per
core; they run while the other diagnosis tests do, and a test that asks for its case waits for it
and asserts on the result (an error in a case is raised in its own test). ``DELAN_TEST_WORKERS=1``
(or one core) computes each case in the test process when its test asks, and so does a
pytest-xdist worker (pytest.ini: the workers already use every core; a pool of each would compute
every collected case in every worker, and keep running beside the real-time tests).
"""

from __future__ import annotations

import multiprocessing
import os
from collections.abc import Callable, Iterable
from concurrent.futures import Executor, ProcessPoolExecutor
from functools import cache, partial
from typing import Any

import pytest

from delan_ros.diagnose import diagnose
from delan_ros.robot import load_robot

from . import randomsuite

Key = tuple[int, int | None, str | None]  # seed, hidden effects (None: random), robot (None: random)
Diagnosed = tuple[Any, Any, dict]  # case, diagnosis result, score row


def diagnosed(key: Key) -> Diagnosed:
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


class CasePool:
    """The cases of ``items`` (in their order), computed in the background; :meth:`result` of one."""

    def __init__(self, items: Iterable[pytest.Item]) -> None:
        keys = list(dict.fromkeys(k for k in map(case_key, items) if k is not None))
        workers = min(len(keys), os.cpu_count() or 1, int(os.environ.get("DELAN_TEST_WORKERS", "2")))
        if os.environ.get("PYTEST_XDIST_WORKER"):
            workers = 1
        self._pool: Executor | None = None
        if workers <= 1:
            self._results: dict[Key, Callable[[], Diagnosed]] = {k: cache(partial(diagnosed, k))
                                                                 for k in keys}
            return
        self._pool = ProcessPoolExecutor(workers, mp_context=multiprocessing.get_context("spawn"))
        self._results = {k: self._pool.submit(diagnosed, k).result for k in keys}

    def result(self, key: Key) -> Diagnosed:
        """The case's (case, result, score row): waits for it; raises the error it raised."""
        return self._results[key]()

    def close(self) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=True)
