"""The recipe of docs/extending.md: a toy catalogue effect in one class, in a catalogue of the test's
own (the default one is left alone), is simulated (catalogue and closed loop) and diagnosed without
touching any other module."""

from __future__ import annotations

import numpy as np
import pytest

from delan_ros.diagnose import diagnose
from delan_ros.diagnose.lookalikes import lookalikes
from delan_ros.robot import load_robot
from delan_ros.sim.catalogue import CATALOGUE, Catalogue, Effect, ParamSpec, TermInputs
from delan_ros.sim.closed_loop import run_closed_loop
from delan_ros.sim.effects import Effects, apply_effects
from delan_ros.sim.trajectories import Fourier

from .simdata import simulate


class QuadraticFriction(Effect):
    """Toy effect: tau += k qd |qd| (k [N m s^2/rad^2] per joint)."""

    name = "quadratic_friction"
    params = (ParamSpec("k", "joint", "N m s^2/rad^2"),)
    friction = True
    lookalikes = ("viscous_friction",)
    tell_apart = {"viscous_friction": "record slow and fast motion"}

    def torque(self, x: TermInputs, p: dict) -> np.ndarray:
        return p["k"] * x.qd * np.abs(x.qd)

    def columns(self, ctx, nonlinear=None) -> np.ndarray:
        qd = ctx.data.qd
        return (qd * np.abs(qd))[:, :, None]

    def plausible(self, p, joints, robot) -> list[str]:
        return [f"k < 0 on joints {joints}"] if np.any(p["k"][joints] < 0) else []


@pytest.fixture
def toy() -> Catalogue:
    """The default catalogue with the toy effect added (a new catalogue; the default is unchanged)."""
    return CATALOGUE.with_effect(QuadraticFriction())


def test_toy_effect_is_simulated_and_diagnosed(toy):
    robot = load_robot("ur10e")
    name = QuadraticFriction.name
    assert name in toy and name not in CATALOGUE
    k = np.array([0.0, 6.0, 0.0, 0.0, 1.5, 0.0])
    effects = Effects.from_dict({name: {"k": k}}, toy)
    assert effects[name]["k"].tolist() == k.tolist()
    with pytest.raises(ValueError, match="needs 6 value"):
        Effects.from_dict({name: {"k": [1.0, 2.0]}}, toy)
    with pytest.raises(ValueError, match="unknown effect"):  # not in the default catalogue
        Effects.from_dict({name: {"k": k}})

    # the catalogue adds exactly the toy torque
    q = np.zeros((3, 6))
    qd = np.tile([0.5, -0.7, 0.2, 0.1, 0.9, -0.3], (3, 1))
    extra = apply_effects(robot, q, qd, q, effects) - apply_effects(robot, q, qd, q, {})
    np.testing.assert_allclose(extra, k * qd * np.abs(qd) / robot.drive_gain, atol=1e-12)

    # the closed loop's plant applies it as friction: tracking on joint 1 gets worse
    traj = Fourier(q_center=np.array([0.0, -1.4, 1.2, -1.3, -1.57, 0.0]),
                   a=np.full((2, 6), 0.3), b=np.zeros((2, 6)), base_hz=0.5)
    plain = run_closed_loop(robot, traj, 1.0)
    loaded = run_closed_loop(robot, traj, 1.0, plant_effects=effects)
    assert plain.rmse.max() < 1e-6 and loaded.rmse[1] > 0.01

    # diagnose finds it on its joints with its parameter (the catalogue told, the default kept)
    data = simulate(robot, effects, 6101, noise=0.01)
    result = diagnose(robot, data, catalogue=toy)
    assert [f.effect for f in result.findings] == [name]
    assert result.findings[0].joints == [1, 4]
    np.testing.assert_allclose(result.findings[0].parameters["k"][[1, 4]], k[[1, 4]], rtol=0.05)


def test_lookalikes_of_an_unregistered_effect_is_an_error(toy):
    with pytest.raises(ValueError, match="unknown effect"):
        lookalikes(CATALOGUE, "quadratic_friction")
    assert lookalikes(toy, "quadratic_friction") == ("viscous_friction",)
    assert "coulomb_friction" in lookalikes(CATALOGUE, "viscous_friction")


def test_a_catalogue_refuses_a_name_twice_and_bad_components():
    with pytest.raises(ValueError, match="already registered"):
        CATALOGUE.with_effect(CATALOGUE.component("viscous_friction"))
    swapped = CATALOGUE.with_effect(QuadraticFriction()).with_effect(QuadraticFriction(), replace=True)
    assert swapped.names == CATALOGUE.names + ("quadratic_friction",)

    class Nameless(Effect):
        pass

    class Staged(QuadraticFriction):
        name = "staged"
        acts_on = "nowhere"

    for bad in (Nameless(), Staged()):
        with pytest.raises(ValueError):
            CATALOGUE.with_effect(bad)
