"""The ``delan bench`` runner: inference speed (:mod:`delan_ros.models.bench`) + training throughput.

The training throughput is samples/s of Adam steps on random data with the current + kinematic loss
(:func:`delan_ros.training.losses.total_loss`), one thread; weights are random.
"""

from __future__ import annotations

import time
from typing import Any, Sequence

import torch

from delan_ros.models.bench import inference_report, make_model, one_thread, smooth_inputs
from delan_ros.models.fast import keep_heap_memory
from delan_ros.models.nominal import nominal_terms
from delan_ros.models.registry import MODELS
from delan_ros.robot import load_robot
from delan_ros.training.losses import total_loss

TRAINING_MODELS = ("delan-motor", "delan-mkf", "delan-mjf", "ffnn")


def training_throughput(name: str, robot: Any, *, steps: int = 15, batch: int = 256) -> float:
    """Training samples/s of one model (Adam steps on random data, current + kinematic loss)."""
    net = make_model(name, robot)
    opt = torch.optim.Adam(net.parameters(), lr=1e-3)
    q, qd, qdd, w = (torch.as_tensor(x) for x in smooth_inputs(batch, 1))
    dof = q.shape[1]
    b = {"q": q, "qd": qd, "qdd": qdd, "wrench": w, "current": torch.zeros(batch, dof),
         "z": torch.tanh(qd), "p": torch.zeros(batch, 3),
         "R": torch.eye(3, dtype=torch.float64).expand(batch, 3, 3), "twist_local": w}
    weight = torch.ones(dof, dtype=torch.float64)
    nominal = None
    if net.uses_nominal:
        nominal = {k: torch.as_tensor(v) for k, v in nominal_terms(
            robot, q.numpy(), qd.numpy(), rigid=net.nominal_rigid, kinematics=net.nominal_kinematics).items()}

    def step() -> None:
        terms = net.terms(torch, net.torch_params(), q, qd, qdd, w if net.spec.uses_wrench else None,
                          b["z"] if net.uses_presliding else None, nominal)
        loss, _ = total_loss(terms, b, weight, 1.0)
        opt.zero_grad()
        loss.backward()
        opt.step()

    step()
    t0 = time.perf_counter()
    for _ in range(steps):
        step()
    return steps * batch / (time.perf_counter() - t0)


def run_bench(models: Sequence[str] | None = None, robot: str = "ur10e", *,
              min_seconds: float = 0.3, training: bool = True) -> dict[str, Any]:
    """The ``delan bench`` report: inference us/sample at batch 1 and 1000 + baselines + training.

    Returns:
        ``{"inference": {name: {"batch1_us", "batch1000_us"}}, "baselines": [...],
        "training": {name: {"samples_per_s"}}, "threads": 1, "device": ...}``
    """
    keep_heap_memory()  # as in the estimator node (an explicit opt-in of the program)
    names = list(models) if models else list(MODELS)
    with one_thread() as pools:
        robot_model = load_robot(robot)  # once, for the inference and the training rows
        report = inference_report(names, robot_model, min_seconds)
        if training:
            for name in TRAINING_MODELS:
                if name in names:
                    report["training"][name] = {"samples_per_s": training_throughput(name, robot_model)}
    report["thread_pools"] = {f"{p['internal_api']} ({p['prefix']})": p["num_threads"]
                              for p in pools}
    return report
