"""Overlays: round trip, errors, merging, and --extends reporting only what changed."""

from __future__ import annotations

import numpy as np
import pytest

from delan_ros.diagnose import diagnose
from delan_ros.diagnose.fit import merge_effects
from delan_ros.sim.overlay import load_overlay, write_overlay
from delan_ros.robot import load_robot
from delan_ros.sim.effects import apply_effects, rigid_body_torque

from .simdata import multisine, simulate


def payload_torque(robot, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray,
                   mass: float, com: np.ndarray = (0.0, 0.0, 0.0),
                   inertia: np.ndarray = (0.0,) * 6) -> np.ndarray:
    """Extra rigid-body torque (N, 6) [N m] of a payload on the flange (RNEA with - without)."""
    effects = {"payload": {"mass": mass, "com": com, "inertia": inertia}}
    return rigid_body_torque(robot, q, qd, qdd, effects) - robot.rnea_batch(q, qd, qdd)

FRICTION = {"viscous_friction": {"b": [9.0, 8.0, 5.0, 2.0, 1.5, 1.5]},
            "coulomb_friction": {"c": [6.0, 7.0, 4.0, 2.0, 1.8, 1.6]}}


@pytest.fixture(scope="module")
def robot():
    return load_robot("ur10e")


def test_round_trip_gives_the_same_currents(robot, tmp_path):
    effects = {**FRICTION, "payload": {"mass": 1.5, "com": [0.0, 0.01, 0.04]},
               "time_delay": {"delay_s": 0.012}}
    path = write_overlay(tmp_path / "o.yaml", "ur10e", effects, provenance={"sources": ["x"]})
    loaded = load_overlay(path, "ur10e")
    stamps, q, qd, qdd = multisine(77, duration=5.0)
    np.testing.assert_allclose(apply_effects(robot, q, qd, qdd, loaded, stamps=stamps),
                               apply_effects(robot, q, qd, qdd, effects, stamps=stamps))


@pytest.mark.parametrize("text,message", [
    ("robot: ur5\neffects: {}\n", "not 'ur10e'"),
    ("robot: ur10e\neffects: {warp_drive: {}}\n", "unknown effect"),
    ("robot: ur10e\neffects: {payload: {com: [0, 0, 0]}}\n", "missing parameter 'mass'"),
    ("- just a list\n", "not a params overlay"),
    ("robot: [unclosed\n", "not valid YAML"),
])
def test_bad_overlays_are_refused(tmp_path, text, message):
    path = tmp_path / "bad.yaml"
    path.write_text(text)
    with pytest.raises(ValueError, match=message):
        load_overlay(path, "ur10e")


def test_merged_payloads_add_up_as_rigid_bodies(robot):
    first = {"mass": 2.0, "com": [0.02, 0.0, 0.05], "inertia": [0.01, 0.01, 0.02, 0, 0, 0]}
    second = {"mass": 0.7, "com": [-0.03, 0.01, 0.12], "inertia": [0.0] * 6}
    merged = merge_effects({"payload": first}, {"payload": second})["payload"]
    _, q, qd, qdd = multisine(78, duration=2.0)
    np.testing.assert_allclose(payload_torque(robot, q, qd, qdd, **merged),
                               payload_torque(robot, q, qd, qdd, **first)
                               + payload_torque(robot, q, qd, qdd, **second), atol=1e-9)


def test_merged_tilts_compose_and_friction_adds():
    merged = merge_effects({"gravity_tilt": {"angle_rad": 0.02, "axis": [1, 0, 0]},
                            "viscous_friction": {"b": 1.0}},
                           {"gravity_tilt": {"angle_rad": 0.02, "axis": [1, 0, 0]},
                            "viscous_friction": {"b": [0.5, 0, 0, 0, 0, 0]}})
    assert merged["gravity_tilt"]["angle_rad"] == pytest.approx(0.04)
    np.testing.assert_allclose(merged["viscous_friction"]["b"], [1.5, 1, 1, 1, 1, 1])


def test_extends_reports_only_what_changed(robot, tmp_path):
    unloaded = simulate(robot, FRICTION, 7411, noise=0.01)
    first = diagnose(robot, unloaded)
    assert {f.effect for f in first.findings} == set(FRICTION)
    overlay = write_overlay(tmp_path / "friction.yaml", "ur10e", first.effects)

    payload = {"mass": 2.7, "com": [0.01, -0.02, 0.06]}
    loaded = simulate(robot, {**FRICTION, "payload": payload}, 7433, noise=0.01)
    second = diagnose(robot, loaded, base=load_overlay(overlay, "ur10e"))
    assert [f.effect for f in second.findings] == ["payload"]
    assert second.findings[0].parameters["mass"] == pytest.approx(2.7, rel=0.05)
    # the extended model of the second run holds both: the friction it extended and the payload
    assert set(second.effects) == set(FRICTION) | {"payload"}
    # and a third recording like the second, diagnosed against that, shows nothing new
    again = simulate(robot, {**FRICTION, "payload": payload}, 7457, noise=0.01)
    assert diagnose(robot, again, base=second.effects).findings == []


def test_a_bare_effects_mapping_is_an_overlay_too(tmp_path):
    path = tmp_path / "effects.yaml"
    path.write_text("viscous_friction: {b: 2.0}\ntime_delay: {delay_s: 0.01}\n")
    loaded = load_overlay(path, "ur10e")
    assert set(loaded) == {"viscous_friction", "time_delay"}
    np.testing.assert_allclose(loaded["viscous_friction"]["b"], np.full(6, 2.0))
