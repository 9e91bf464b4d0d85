"""Rotor inertia on the raw forward-difference acceleration (motor models, ``rotor_acceleration``)."""

from __future__ import annotations

import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from delan_ros.models.motor import motor_acceleration
from delan_ros.models.networks import softplus
from delan_ros.models.zoo import ModelConfig
from delan_ros.robot import load_robot
from delan_ros.training.config import TrainConfig
from delan_ros.training.evaluation import evaluate_dataset
from delan_ros.training.trainer import train_model

sys.path.insert(0, str(Path(__file__).parent))
from nominal_data import VISCOUS, nominal_dataset  # noqa: E402

ROTOR = np.array([3.0, 3.0, 1.5, 0.5, 0.5, 0.5])  # [kg m^2], joint side
SMALL = dict(hidden=(32, 32), kin_hidden=(32, 32), blackbox_hidden=(32, 32))


def test_motor_acceleration_is_the_forward_difference_per_trajectory() -> None:
    rng = np.random.default_rng(0)
    t = np.cumsum(rng.uniform(0.008, 0.012, 40))  # jittered stamps
    qd = rng.normal(size=(40, 6))
    traj = np.repeat([0, 1], 20)
    a = motor_acceleration(qd, t, traj)
    for k in (0, 7, 18):
        np.testing.assert_allclose(a[k], (qd[k + 1] - qd[k]) / (t[k + 1] - t[k]), rtol=1e-12)
    np.testing.assert_allclose(a[19], a[18])  # last sample of a run: the step before it
    np.testing.assert_allclose(a[20], (qd[21] - qd[20]) / (t[21] - t[20]), rtol=1e-12)
    with pytest.raises(ValueError):
        motor_acceleration(qd, t[::-1], traj)  # time going backwards
    with pytest.raises(ValueError):
        motor_acceleration(qd, t[:10])
    with pytest.raises(ValueError):
        motor_acceleration(qd[:1], t[:1])


def _vibrating(robot, n_traj: int, seed: int):
    """Nominal data whose measured velocity carries a 6-14 Hz vibration that only the rotor feels.

    Current = (RNEA(q, qd, qdd) + viscous + I_r (a - qdd)) / gain: the rigid body sees the smooth
    acceleration qdd, the rotor inertia I_r the raw velocity step a after each sample.
    """
    ds = nominal_dataset(robot, n_traj, seconds=5.0, seed=seed)
    rng = np.random.default_rng(100 + seed)
    f = rng.uniform(6.0, 14.0, (n_traj, 6))
    vib = 0.05 * np.sin(2 * np.pi * f[ds.trajectory] * ds.t[:, None] + rng.uniform(0, 6, 6))
    qd = ds.qd + vib
    a = motor_acceleration(qd, ds.t, ds.trajectory)
    tau = robot.rnea_batch(ds.q, qd, ds.qdd) + VISCOUS * qd + ROTOR * (a - ds.qdd)
    return replace(ds, qd=qd, current=robot.current(tau))


def test_motor_model_learns_the_rotor_inertia_that_the_old_one_cannot() -> None:
    robot = load_robot("ur10e")
    train, test = _vibrating(robot, 6, 0), _vibrating(robot, 3, 1)
    scores, models = {}, {}
    for on in (True, False):
        config = TrainConfig(model="delan-motor", epochs=4, batch_size=128, progress=False, threads=1,
                             model_config=ModelConfig(**SMALL, rotor_acceleration=on))  # type: ignore[arg-type]
        models[on] = train_model(train, config, robot).model
        scores[on] = evaluate_dataset(models[on], test)
    print("R2 with / without the rotor term:", scores[True].r2_mean, scores[False].r2_mean)
    assert scores[True].r2_mean > 0.99, scores[True].r2
    assert scores[False].r2_mean < scores[True].r2_mean - 0.02, (scores[False].r2, scores[True].r2)
    learned = softplus(np, models[True].P["mf_ir_raw"])
    np.testing.assert_allclose(learned, ROTOR, rtol=0.1)
    # streaming (no next sample): the rotor term is left out, exactly the term-free prediction
    model = models[True]
    q, qd, qdd = test.q[:50], test.qd[:50], test.qdd[:50]
    a = motor_acceleration(qd, test.t[:50])
    model.reset_state()
    full = model.predict(q, qd, qdd, qdd_motor=a)
    model.reset_state()
    bare = model.predict(q, qd, qdd)
    np.testing.assert_allclose(full.current - bare.current, learned * (a - qdd) / model.drive_gain,
                               atol=1e-12)
    np.testing.assert_allclose(full.tau_inertial - bare.tau_inertial, learned * (a - qdd), atol=1e-12)
    model.reset_state()
    ref = model.predict_reference(q, qd, qdd, qdd_motor=a)  # generic path == fast path
    for key in ("current", "tau", "tau_inertial", "tau_friction"):
        np.testing.assert_allclose(getattr(full, key), getattr(ref, key), rtol=0, atol=1e-10, err_msg=key)


def test_model_files_from_before_the_rotor_term_load_without_it() -> None:
    old = ModelConfig.from_dict({"hidden": [64, 64], "presliding_play": 1.5e-4})
    assert old.rotor_acceleration is False
    assert ModelConfig.from_dict({}).rotor_acceleration is True
    assert ModelConfig.from_dict(ModelConfig().to_dict()).rotor_acceleration is True
