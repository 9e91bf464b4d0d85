"""docs/extending.md "Adding a model term": a toy term added through the recipe works end to end."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest
import torch

sys.path.insert(0, str(Path(__file__).resolve().parent))

from nominal_data import nominal_dataset  # noqa: E402

import delan_ros.models.terms as terms  # noqa: E402
from delan_ros.robot import load_robot  # noqa: E402
from delan_ros.models.modelfile import load_checkpoint_model, save_model  # noqa: E402
from delan_ros.training.config import TrainConfig  # noqa: E402
from delan_ros.training.trainer import train_model  # noqa: E402

SPRING = np.array([40.0, 0.0, 0.0, 0.0, 0.0, 0.0])  # N m / rad: a balancing spring on joint 1


class JointSpring:
    """The recipe's example: an additive torque k_j q_j per joint, k started by least squares."""

    name = "spring"

    def applies(self, spec, config) -> bool:
        return spec.name == "delan-motor"

    def register(self, net) -> None:
        net.register_parameter("spring_k", torch.nn.Parameter(torch.zeros(net.n, dtype=torch.float64)))

    def training_tensors(self, net, robot, q, qd, qdd) -> dict:
        return {}

    def torque(self, xp, P, q, qd, qdd, nominal):
        return P["spring_k"] * q

    def least_squares(self, net, robot, q, qd, qdd) -> np.ndarray:
        return q[:, :, None] * np.eye(net.n)[None]  # (N, n, n): joint j's torque only from k_j

    def set_least_squares(self, net, x) -> dict:
        with torch.no_grad():
            net.spring_k.copy_(torch.as_tensor(x))
        return {"spring": list(map(float, x))}


def test_a_toy_term_added_through_the_recipe(monkeypatch, tmp_path: Path) -> None:
    monkeypatch.setattr(terms, "TERMS", [*terms.TERMS, JointSpring()])
    robot = load_robot("ur10e")
    ds = nominal_dataset(robot, 3, seconds=5.0, seed=3, friction=True)
    ds.current = ds.current + SPRING * ds.q / robot.params.drive_gain
    config = TrainConfig(model="delan-motor", epochs=2, progress=False)
    model = train_model(ds, config, robot).model
    assert [t.name for t in model.net.model_terms] == ["inertial", "stribeck", "velocity_asymmetry",
                                                       "friction_memory", "spring"]
    fit = model.meta["metrics"]["friction_init"]["spring"]
    assert fit[0] == pytest.approx(SPRING[0], rel=0.05)  # found by the least-squares start
    assert max(abs(v) for v in fit[1:]) < 0.1 * SPRING[0]
    rng = np.random.default_rng(0)
    q, qd, qdd = rng.normal(size=(600, 6)), rng.normal(size=(600, 6)), rng.normal(size=(600, 6))
    z = np.tanh(rng.normal(size=(600, 6)))
    model.batch_float32 = False
    fast, ref = model.predict(q, qd, qdd, z=z), model.predict_reference(q, qd, qdd, z=z)
    for key in ("current", "tau", "tau_friction"):
        np.testing.assert_allclose(getattr(fast, key), getattr(ref, key), rtol=0, atol=1e-9, err_msg=key)
    k = model.P["spring_k"]
    bare = model.net.terms(np, model.P, q, qd, qdd, None, z, model._nominal(q, qd))
    assert np.abs(bare["tau_friction"] - ref.tau_friction).max() == 0.0
    path = save_model(tmp_path / "m.pt", model, gear_ratio=robot.params.gear_ratio,
                      max_torque=robot.params.max_torque, drive_gain=robot.params.drive_gain)
    again = load_checkpoint_model(path)
    again.batch_float32 = False
    np.testing.assert_array_equal(again.P["spring_k"], k)
    np.testing.assert_allclose(again.predict(q, qd, qdd, z=z).current, fast.current, rtol=0, atol=1e-12)
