"""Inference speed benchmark (``delan bench``): per-sample microseconds on one CPU thread.

Compares every zoo model's autograd-free numpy inference (the fused path of
:mod:`delan_ros.models.fast` where a model has one) with baselines run in the same process: the
generic reference path (``<name>[reference]``: :meth:`ZooModel.terms` with numpy, the previous
implementation), the fused path with float64 batches (``<name>[float64]``; the default runs the
networks and the nominal prior of batches in float32), a *naive autograd* DeLaN-MKF (the usual
implementation: dH/dq, g and J by ``torch.autograd.grad`` on the networks, one backward per output
entry), the nominal Pinocchio model and the vectorised nominal terms. ``batch*_us`` is the median
of 5 rounds of wall-clock time per sample, ``batch*_cpu_us`` the best round of process CPU time per
sample (the cost of the computation itself, least disturbed by other processes on a shared
machine). Everything runs under :func:`one_thread` (torch and every BLAS / OpenMP pool limited to
one thread by threadpoolctl), so CPU time is at most the wall time. Weights are random: the speed
of a model does not depend on their values. The ``delan bench`` runner, which adds the training throughput, is
:func:`delan_ros.training.bench.run_bench`.
"""

from __future__ import annotations

import logging
import os
import time
from contextlib import contextmanager
from dataclasses import dataclass
from typing import Any, Callable, Iterator, Sequence

import numpy as np
import torch
from threadpoolctl import threadpool_info, threadpool_limits

from delan_ros.models.nominal import NominalModel, nominal_terms
from delan_ros.models.registry import MODELS
from delan_ros.models.trained import TrainedModel
from delan_ros.models.zoo import ModelConfig, Normalisation, ZooModel
from delan_ros.robot.model import RobotModel

log = logging.getLogger(__name__)


@contextmanager
def one_thread() -> Iterator[list[dict[str, Any]]]:
    """torch and every BLAS / OpenMP thread pool limited to one thread; restored afterwards.

    Yields:
        the pools as threadpoolctl sees them inside (``num_threads`` 1 each).
    """
    before = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        with threadpool_limits(limits=1):
            yield threadpool_info()
    finally:
        torch.set_num_threads(before)


def make_model(name: str, robot: Any, config: ModelConfig | None = None) -> ZooModel:
    """An untrained zoo model ``name`` for ``robot`` (random weights, unit normalisation)."""
    p = robot.params
    return ZooModel(name, config or ModelConfig(), gear_ratio=p.gear_ratio, drive_gain=p.drive_gain,
                    max_torque=p.max_torque, norm=Normalisation())


def smooth_inputs(n: int, seed: int = 0) -> list[np.ndarray]:
    """q, qd, qdd, wrench of n consecutive samples of a smooth motion at 500 Hz."""
    rng = np.random.default_rng(seed)
    t = np.arange(n)[:, None] / 500.0 + rng.uniform(0, 10)
    w, a = 2 * np.pi * rng.uniform(0.1, 0.5, 6), rng.uniform(0.2, 1.0, 6)
    q, qd, qdd = a * np.sin(w * t), a * w * np.cos(w * t), -a * w * w * np.sin(w * t)
    return [q, qd, qdd, 20.0 * np.sin(3 * t + np.arange(6))]


@dataclass(frozen=True)
class Timing:
    """Time per sample [us]: median of 5 rounds of wall time, best round of process CPU time."""

    wall_us: float
    cpu_us: float


def time_per_sample(fn: Callable[[], Any], batch: int, *, min_seconds: float = 0.3,
                    min_calls: int = 3) -> Timing:
    """Wall and CPU time per sample [us] of ``fn`` processing ``batch`` samples (5 rounds)."""
    fn()  # warm-up
    rounds, cpu_rounds = [], []
    for _ in range(5):
        calls, t0, c0 = 0, time.perf_counter(), time.process_time()
        while calls < min_calls or time.perf_counter() - t0 < min_seconds / 5:
            fn()
            calls += 1
        rounds.append((time.perf_counter() - t0) / calls)
        cpu_rounds.append((time.process_time() - c0) / calls)
    return Timing(float(np.median(rounds)) / batch * 1e6, float(np.min(cpu_rounds)) / batch * 1e6)


def timing_row(fn: Callable[..., Any], batches: dict[int, list[np.ndarray]], min_seconds: float
               ) -> dict[str, float]:
    """batch1_us, batch1000_us (wall) and batch1_cpu_us, batch1000_cpu_us of fn(q, qd, qdd, wrench)."""
    row: dict[str, float] = {}
    for batch, (q, qd, qdd, w) in batches.items():
        timing = time_per_sample(lambda: fn(q, qd, qdd, w), batch, min_seconds=min_seconds)
        row[f"batch{batch}_us"], row[f"batch{batch}_cpu_us"] = timing.wall_us, timing.cpu_us
    return row


class NaiveAutogradMKF:
    """DeLaN-MKF with every derivative by torch autograd (the baseline of the speed benchmark)."""

    def __init__(self, net: ZooModel, robot: Any) -> None:
        if net.spec.external != "kf":
            raise ValueError("the naive baseline is DeLaN-MKF")
        self.net, self.robot = net, robot
        self.P = {k: v.detach() for k, v in net.torch_params().items()}

    def predict(self, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray, wrench: np.ndarray) -> np.ndarray:
        """Current (N, 6) with dH/dq, dV/dq and J from autograd."""
        from delan_ros.models import jacobian as jac
        from delan_ros.models.lagrangian import assemble_cholesky
        from delan_ros.models.motor import motor_friction
        from delan_ros.models.networks import mlp, softplus

        net, P = self.net, self.P
        qt = torch.as_tensor(q).requires_grad_(True)
        qd_t, qdd_t, w = (torch.as_tensor(x) for x in (qd, qdd, wrench))
        n, N = 6, qt.shape[0]
        feat = torch.cat([torch.cos(qt), torch.sin(qt)], -1)
        y, _ = mlp(torch, P, "lv", net.lv.n_layers, feat, None, net.config.activation)
        L, _ = assemble_cholesky(torch, y[:, :21], torch.zeros(N, n, 21, dtype=torch.float64),
                                 P["sd"], P["so"], net.config.diag_shift)
        arm = softplus(torch, P["armature_raw"])
        H = L @ L.swapaxes(-1, -2) + torch.diag(arm)
        V = net.config.potential_scale * y[:, 21]
        g = torch.autograd.grad(V.sum(), qt, create_graph=False, retain_graph=True)[0]
        nom = {k: torch.as_tensor(v) for k, v in nominal_terms(self.robot, q, qd).items()}
        dH = torch.stack([torch.stack([torch.autograd.grad(H[:, i, j].sum(), qt, retain_graph=True)[0]
                                       for j in range(n)], 1) for i in range(n)], 1)  # (N, i, j, k)
        Hdot = (dH * qd_t[:, None, None, :]).sum(-1)
        c = (Hdot @ qd_t[..., None])[..., 0] - 0.5 * torch.einsum("ni,nijk,nj->nk", qd_t, dH, qd_t)
        ky, _ = mlp(torch, P, "knet", net.knet.n_layers, feat, None, net.config.activation)
        dky = torch.stack([torch.autograd.grad(ky[:, k].sum(), qt, retain_graph=True)[0]
                           for k in range(9)], -1)  # (N, q, out)
        with torch.no_grad():
            R, dR = jac.rotation_6d(torch, ky[:, 3:9].detach(), dky[:, :, 3:9])
            J = jac.kinematic_jacobian(torch, dky[:, :, :3], R, dR)
            tau_rb = ((H + nom["H"]) @ qdd_t[..., None])[..., 0] + c + nom["c"] + g + nom["g"]
            r = P["gear"] * torch.exp(P["log_r"])
            fr = motor_friction(torch, P, "mf", qd_t, tau_rb, None, r)
            tau = tau_rb + fr - jac.external_torque_base(torch, J, R, w)
            return (tau / net.drive_gain(torch, P)).numpy()


def inference_report(models: Sequence[str] | None, robot_model: RobotModel,
                     min_seconds: float) -> dict[str, Any]:
    """Inference us/sample at batch 1 and 1000 of ``models`` (default: all) and the baselines, on
    ``robot_model`` (the robot resolved by the caller).

    Returns:
        ``{"inference": {name: {"batch1_us", "batch1000_us", ...}}, "baselines": [...],
        "training": {}, "threads": 1, "device": ...}``; call it under :func:`one_thread`.
    """
    from delan_ros.models.nominal_batch import BatchNominal

    names = list(models) if models else list(MODELS)
    report: dict[str, Any] = {"inference": {}, "training": {}, "threads": 1,
                              "device": f"CPU ({os.cpu_count()} cores visible), numpy inference",
                              "baselines": ["<model>[reference]", "<model>[float64]",
                                            "naive-autograd-delan-mkf", "nominal-pinocchio",
                                            "nominal-vectorised", "nominal-vectorised[float32]"],
                              "targets_us": {"batch1_us": 100.0, "batch1000_us": 5.0},
                              "load_average_start": list(os.getloadavg())}
    batches = {1: smooth_inputs(1), 1000: smooth_inputs(1000)}
    for name in names:
        model = TrainedModel(make_model(name, robot_model), robot=robot_model.name,
                             joint_names=robot_model.joint_names, robot_model=robot_model)
        report["inference"][name] = timing_row(model.predict, batches, min_seconds)
        log.info("%s: %s", name, report["inference"][name])
    for name in ("delan-mkf", "delan-mjf"):
        if name in names:  # the generic path (ZooModel.terms with numpy) of the same model
            model = TrainedModel(make_model(name, robot_model), robot=robot_model.name,
                                 joint_names=robot_model.joint_names, robot_model=robot_model)
            report["inference"][f"{name}[reference]"] = timing_row(model.predict_reference, batches, min_seconds)
            model.batch_float32 = False  # the fused path with float64 batches
            report["inference"][f"{name}[float64]"] = timing_row(model.predict, batches, min_seconds)
    for name in ("delan-mkf", "delan-mjf"):  # the same heads without the Pinocchio prior calls
        if name in names:
            net = make_model(name, robot_model, ModelConfig(prior="init", kin_prior="pretrain"))
            model = TrainedModel(net, robot=robot_model.name, joint_names=robot_model.joint_names,
                                 robot_model=robot_model)
            report["inference"][f"{name}[network-only]"] = timing_row(model.predict, batches, min_seconds)
    naive = NaiveAutogradMKF(make_model("delan-mkf", robot_model), robot_model)
    nominal = NominalModel(robot_model)
    vectorised = BatchNominal(robot_model)
    f32 = lambda x: np.atleast_2d(x).astype(np.float32)  # noqa: E731
    for label, fn in (("naive-autograd-delan-mkf", naive.predict), ("nominal-pinocchio", nominal.predict),
                      ("nominal-vectorised", lambda q, qd, qdd, w: vectorised.terms(
                          np.atleast_2d(q), np.atleast_2d(qd), kinematics="kf")),
                      ("nominal-vectorised[float32]", lambda q, qd, qdd, w: vectorised.terms(
                          f32(q), f32(qd), kinematics="kf"))):
        report["inference"][label] = timing_row(fn, batches, min_seconds)
    report["load_average_end"] = list(os.getloadavg())
    return report


def format_report(report: dict[str, Any]) -> str:
    """A text table of a bench report (per-sample us, ratio to the naive autograd baseline)."""
    inf = report["inference"]
    base = inf.get("naive-autograd-delan-mkf", {})
    lines = [f"{'model':28s} {'batch1 [us]':>12s} {'batch1000 [us]':>15s} {'cpu b1 / b1000':>16s} "
             f"{'speed-up vs naive':>18s}"]
    for name, row in inf.items():
        ratio = ""
        if base:
            ratio = f"{base['batch1_us'] / row['batch1_us']:6.1f}x / {base['batch1000_us'] / row['batch1000_us']:6.1f}x"
        cpu = f"{row.get('batch1_cpu_us', float('nan')):7.1f} / {row.get('batch1000_cpu_us', float('nan')):6.2f}"
        lines.append(f"{name:28s} {row['batch1_us']:12.1f} {row['batch1000_us']:15.2f} {cpu:>16s} {ratio:>18s}")
    if "load_average_start" in report:
        lines.append("load average (1/5/15 min) at start: "
                     + " ".join(f"{x:.2f}" for x in report["load_average_start"])
                     + ", at end: " + " ".join(f"{x:.2f}" for x in report.get("load_average_end", [])))
    if "thread_pools" in report:
        lines.append("threads: torch 1, " + ", ".join(f"{k} {v}"
                                                     for k, v in report["thread_pools"].items()))
    for name, row in report.get("training", {}).items():
        lines.append(f"training {name}: {row['samples_per_s']:.0f} samples/s (1 thread, batch 256)")
    return "\n".join(lines)
