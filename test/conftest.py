"""Shared test fixtures: ../shared location (tests skip cleanly without it), DDS on localhost."""

from __future__ import annotations

import fcntl
import os
import random
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import pytest
from threadpoolctl import threadpool_limits

REPO = Path(__file__).resolve().parents[1]
SHARED = Path(os.environ.get("DELAN_SHARED", REPO.parent / "shared"))

# Real DDS, but only on this machine and in a domain of our own: one per pytest-xdist worker of a run
# (workers share PYTEST_XDIST_TESTRUNUID and are numbered gw0, gw1, ...), else one per process. A
# ROS_DOMAIN_ID set before pytest is kept; one chosen here (marked) is replaced in each worker, which
# inherits the controller's environment.
os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
if "ROS_DOMAIN_ID" not in os.environ or os.environ.get("DELAN_TEST_DOMAIN") == os.environ["ROS_DOMAIN_ID"]:
    _worker = os.environ.get("PYTEST_XDIST_WORKER", "")
    if _worker.startswith("gw"):
        _domain = random.Random(os.environ.get("PYTEST_XDIST_TESTRUNUID", "")).randint(1, 80) \
            + int(_worker[2:]) % 20
    else:
        _domain = random.Random(os.getpid()).randint(1, 100)
    os.environ["ROS_DOMAIN_ID"] = os.environ["DELAN_TEST_DOMAIN"] = str(_domain)


# One BLAS / OpenMP thread per test process, as the trainer (TrainConfig.threads), `delan bench` and
# the reproduce workers already use: .ci/run exports OMP_NUM_THREADS=2, and on the shared 2-core
# machine a second OpenBLAS / OpenMP thread spinning beside a loopback server, a node process or
# another job made the small matrix products of training and diagnosis several times slower
# (test/models under load: 150 s of CPU with 2 threads, 65 s with 1). Set before numpy, scipy and
# torch load (children inherit it); pools already loaded are limited too. A test may raise the
# limit for itself (test/models/test_bench_threads.py).
for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ[_var] = "1"
threadpool_limits(limits=1)


# Under pytest-xdist (pytest.ini: -n auto) the tests that check an RTDE stream at 500 Hz sample by
# sample (test/rtde, marked ``realtime`` elsewhere) run alone: the other workers wait between their
# tests. On 2 cores a training test beside them made the recorder miss every other sample (rate
# 250 Hz). A readers-writer lock over the run's workers (flock; a turnstile first, so a waiting
# real-time test is not starved by the others). The own-arm chain streams too, but only needs a
# model trained on what it recorded: it runs beside the others.
REALTIME_DIRS = ("rtde",)
# The longest files (1-2 min each on 2 cores) start first, so that no worker is left with one of
# them at the end while the others idle.
LONGEST_FILES = ("test_listed_failures.py", "test_random.py", "test_reproduce.py")


def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    for item in items:
        path = Path(str(item.path))
        if path.parent.name in REALTIME_DIRS:
            item.add_marker(pytest.mark.realtime)
    items.sort(key=lambda item: Path(str(item.path)).name not in LONGEST_FILES)  # stable


@contextmanager
def _workers_lock(config: pytest.Config, exclusive: bool) -> Iterator[None]:
    run = os.environ.get("PYTEST_XDIST_TESTRUNUID")
    if not run:  # one process: nothing runs beside the test
        yield
        return
    # beside the workers' temporary folders (pytest removes old ones), else in the system's
    factory = getattr(config, "_tmp_path_factory", None)
    folder = factory.getbasetemp().parent if factory is not None else Path(tempfile.gettempdir())
    base = folder / f"delan-pytest-{run}"
    with open(f"{base}.turn", "a") as turn, open(f"{base}.room", "a") as room:
        fcntl.flock(turn, fcntl.LOCK_EX)
        if not exclusive:
            fcntl.flock(turn, fcntl.LOCK_UN)
        fcntl.flock(room, fcntl.LOCK_EX if exclusive else fcntl.LOCK_SH)
        try:
            yield
        finally:
            fcntl.flock(room, fcntl.LOCK_UN)
            fcntl.flock(turn, fcntl.LOCK_UN)


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_protocol(item: pytest.Item, nextitem: pytest.Item | None) -> Iterator[None]:
    with _workers_lock(item.config, item.get_closest_marker("realtime") is not None):
        yield


@pytest.fixture(scope="session")
def shared_dir() -> Path:
    """The read-only ../shared folder; skips the test when it is absent."""
    if not SHARED.is_dir():
        pytest.skip("../shared is not present")
    return SHARED


@pytest.fixture(scope="session")
def ur10e_real(shared_dir: Path) -> Path:
    path = shared_dir / "data" / "ur10e_real"
    if not path.is_dir():
        pytest.skip("../shared/data/ur10e_real is not present")
    return path
