"""Shared test fixtures: ../shared location (tests skip cleanly without it), DDS on localhost."""

from __future__ import annotations

import os
import random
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
