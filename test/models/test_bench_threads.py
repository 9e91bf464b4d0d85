"""`delan bench` runs on one thread: torch and the BLAS pools are limited inside, restored after."""

from __future__ import annotations

import subprocess
import sys

import torch
from threadpoolctl import threadpool_info, threadpool_limits

from delan_ros.models.bench import format_report, one_thread


def _blas_threads() -> list[int]:
    return [p["num_threads"] for p in threadpool_info() if p["user_api"] == "blas"]


def test_one_thread_limits_torch_and_blas_and_restores_them() -> None:
    assert _blas_threads(), "numpy's BLAS is not visible to threadpoolctl"
    with threadpool_limits(limits=2):  # what an unpinned run on the 2-core machine has
        torch.set_num_threads(2)
        try:
            assert set(_blas_threads()) == {2}
            with one_thread() as pools:
                assert set(_blas_threads()) == {1} and torch.get_num_threads() == 1
                assert pools and all(p["num_threads"] == 1 for p in pools)
            assert set(_blas_threads()) == {2} and torch.get_num_threads() == 2
        finally:
            torch.set_num_threads(1)


def test_report_says_which_pools_ran_on_one_thread() -> None:
    row = {"batch1_us": 10.0, "batch1000_us": 1.0, "batch1_cpu_us": 9.0, "batch1000_cpu_us": 0.9}
    text = format_report({"inference": {"x": row}, "thread_pools": {"openblas (libopenblas)": 1}})
    assert "threads: torch 1, openblas (libopenblas) 1" in text and "9.0 /   0.90" in text


# Run in a fresh interpreter: process CPU time counts every thread, and threads other tests leave behind
# (executors, loggers) would be counted as BLAS work here. The share of the CPU time spent outside the
# calling thread does not depend on the load (wall time would).
_CPU_PROBE = """
import time, numpy as np
from threadpoolctl import threadpool_limits
from delan_ros.models.bench import one_thread
a = np.random.default_rng(0).normal(size=(600, 600))
def share_outside_this_thread():
    a @ a  # a pool just resized starts its workers (and they spin a while after a product)
    time.sleep(0.5)
    c0, t0 = time.process_time(), time.thread_time()
    for _ in range(30):
        a @ a
    cpu = time.process_time() - c0
    return (cpu - (time.thread_time() - t0)) / cpu
with threadpool_limits(limits=2):
    with one_thread():
        one = share_outside_this_thread()
    print(share_outside_this_thread(), one)
"""


def test_matrix_products_use_one_core_inside() -> None:
    out = subprocess.run([sys.executable, "-c", _CPU_PROBE], capture_output=True, text=True, timeout=120,
                         check=True)
    two, one = (float(v) for v in out.stdout.split()[-2:])
    assert two > 0.2  # the probe sees a second BLAS thread when there is one
    assert one < 0.05  # inside, the products run on the calling thread alone
