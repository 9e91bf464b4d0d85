"""``Effects``: a frozen, validated value built once at the edges and passed down as it is."""

from __future__ import annotations

import copy
import json
import pickle

import numpy as np
import pytest

from delan_ros.cli import main
from delan_ros.models.overlay_model import OverlayModel
from delan_ros.robot import load_robot
from delan_ros.sim import effects as fx
from delan_ros.sim.catalogue import CATALOGUE
from delan_ros.sim.closed_loop import run_closed_loop
from delan_ros.sim.effects import Effects
from delan_ros.sim.trajectories import Fourier

RAW = {"viscous_friction": {"b": 0.5},
       "payload": {"mass": 1.5, "com": [0.0, 0.0, 0.05]},
       "stribeck": {"c": [1, 1, 1, 0, 0, 0], "s": [2, 2, 2, 0, 0, 0], "v_s": 0.1}}


@pytest.fixture
def normalised(monkeypatch) -> list[str]:
    """The names of the effects validated (normalised) from here on, one entry per validation."""
    seen: list[str] = []
    real = fx._normalised

    def counting(comp, params, check, *dof):
        seen.append(comp.name)
        return real(comp, params, check, *dof)

    monkeypatch.setattr(fx, "_normalised", counting)
    return seen


def test_effects_are_normalised_immutable_and_compare_by_value():
    e = Effects.from_dict(RAW)
    assert list(e) == list(RAW) and e.catalogue is CATALOGUE
    assert e["viscous_friction"]["b"].tolist() == [0.5] * 6 and e["stribeck"]["v_s"] == 0.1
    with pytest.raises(TypeError):
        e["viscous_friction"]["b"] = np.ones(6)  # type: ignore[index]
    with pytest.raises(ValueError):
        e["viscous_friction"]["b"][0] = 2.0  # read-only arrays
    with pytest.raises(AttributeError):
        e.x = 1  # type: ignore[attr-defined]
    with pytest.raises(TypeError):
        Effects({}, CATALOGUE, object())  # only from_dict / none build one
    again = Effects.from_dict(dict(reversed(list(RAW.items()))))
    assert again == e and hash(again) == hash(e)  # the order given does not matter
    assert e != Effects.from_dict({**RAW, "viscous_friction": {"b": 0.6}})
    assert {e: 1}[again] == 1


def test_to_dict_is_plain_yaml_and_reads_back():
    e = Effects.from_dict(RAW)
    plain = e.to_dict()
    assert json.loads(json.dumps(plain)) == plain  # JSON / YAML types only
    assert plain["payload"]["inertia"] == [0.0] * 6  # defaults filled in
    assert Effects.from_dict(plain) == e
    assert pickle.loads(pickle.dumps(e)) == e
    assert copy.deepcopy(e) is e


def test_an_effects_value_is_never_validated_again(normalised):
    robot = load_robot("ur10e")
    e = Effects.from_dict(RAW)
    assert sorted(normalised) == sorted(RAW)
    normalised.clear()
    assert Effects.from_dict(e) is e and fx.as_effects(e) is e
    q = np.tile([0.0, -1.4, 1.2, -1.3, -1.57, 0.0], (4, 1))
    fx.apply_effects(robot, q, q * 0 + 0.1, q * 0, e)
    fx.rigid_body_torque(robot, q, q, q, e)
    OverlayModel(robot, e).predict(q, q * 0 + 0.1, q * 0)
    traj = Fourier(q_center=q[0], a=np.full((1, 6), 0.1), b=np.zeros((1, 6)), base_hz=0.5)
    run_closed_loop(robot, traj, 0.01, rate_hz=1000.0,
                    plant_effects=e.union(Effects.from_dict({"rotor_inertia": {"inertia": 0.5}})))
    assert e.without("payload").where(lambda c: c.friction) == Effects.from_dict(
        {k: RAW[k] for k in ("viscous_friction", "stribeck")})
    # only the two sets built here from plain dicts were validated, nothing downstream
    assert normalised == ["rotor_inertia", "viscous_friction", "stribeck"]


def test_delan_simulate_validates_each_effect_once(normalised, tmp_path):
    (tmp_path / "eff.yaml").write_text("payload: {mass: 1.0, com: [0, 0, 0.05]}\n")
    assert main(["simulate", "--robot", "ur10e", "--out", str(tmp_path / "out"), "--duration", "0.2",
                 "--rate", "100", "--trajectory", "fourier", "--effects", str(tmp_path / "eff.yaml"),
                 "--effect", "viscous_friction:b=0.5", "--effect", "time_delay:delay_s=0.01",
                 "--scenario", "impact", "--no-progress"]) == 0
    # the overlay file, the --effect options and the force scenario's wrench term: once each
    assert sorted(normalised) == ["external_wrench", "payload", "time_delay", "viscous_friction"]
    truth = json.loads((tmp_path / "out" / "truth.json").read_text())
    assert set(truth["effects"]) == {"payload", "viscous_friction", "time_delay", "external_wrench"}


def test_a_bad_effect_is_one_clear_error_at_the_edge(tmp_path, capsys):
    assert main(["simulate", "--robot", "ur10e", "--out", str(tmp_path / "out"), "--duration", "0.2",
                 "--effect", "stribeck:c=1;s=2;v_s=0", "--no-progress"]) != 0
    err = capsys.readouterr().err.strip().splitlines()
    assert err[-1] == "ERROR: effect 'stribeck': v_s must be > 0, got 0.0", err
    assert not (tmp_path / "out").exists()
