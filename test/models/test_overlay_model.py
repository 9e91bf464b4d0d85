"""A `delan diagnose --write-overlay` file as the estimator's model (issue 11 part 4): the calibrated
physics of one unit after one short run. Checked against a hand-written Pinocchio computation and,
end to end, on the bundled real UR10e bags (diagnose on one run, replay / evaluate another)."""

from __future__ import annotations

import json

import numpy as np
import pinocchio as pin
import pytest

from delan_ros.sim.overlay import write_overlay
from delan_ros.estimation.core import make_model
from delan_ros.models.inference import load_model
from delan_ros.resources import resource_dir
from delan_ros.robot.model import inertia_matrix, load_robot

EFFECTS = {"viscous_friction": {"b": [8.0, 6.0, 5.0, 2.0, 1.5, 1.0]},
           "coulomb_friction": {"c": [5.0, 9.0, 3.0, 1.2, 1.0, 0.8]},
           "rotor_inertia": {"inertia": [0.0, 0.0, 0.0, 0.4, 0.0, 0.3]},
           "drive_gain_error": {"gain": [7.2, 11.4, 9.7, 10.4, 10.7, 10.1]},
           "current_offset": {"offset": [0.05, -0.1, 0.02, 0.0, 0.01, -0.02]},
           "payload": {"mass": 2.5, "com": [0.0, 0.01, 0.06], "inertia": [0.01, 0.01, 0.01, 0, 0, 0]},
           "time_delay": {"delay_s": 0.002}}


def test_overlay_model_is_nominal_plus_the_effects(tmp_path) -> None:
    path = write_overlay(tmp_path / "unit.yaml", "ur10e", EFFECTS)
    model = load_model(path, robot="ur10e")
    assert model.robot == "ur10e" and model.not_applied == ("time_delay",)
    np.testing.assert_array_equal(model.drive_gain, EFFECTS["drive_gain_error"]["gain"])
    # by hand: Pinocchio with the payload inertia on the last joint, friction, rotor, gain, offset
    robot = load_robot("ur10e")
    pm = robot.model.copy()
    p = EFFECTS["payload"]
    tool0 = pm.frames[robot.tool0_id]
    pm.inertias[tool0.parentJoint] += tool0.placement.act(
        pin.Inertia(p["mass"], np.array(p["com"]), inertia_matrix(np.array(p["inertia"]))))
    pd = pm.createData()
    rng = np.random.default_rng(2)
    q, qd, qdd = rng.uniform(-2, 2, (5, 6)), rng.uniform(-1, 1, (5, 6)), rng.uniform(-3, 3, (5, 6))
    pred = model.predict(q, qd, qdd)
    rotor = np.array(EFFECTS["rotor_inertia"]["inertia"])
    gain = np.array(EFFECTS["drive_gain_error"]["gain"])
    for k in range(5):
        tau = (pin.rnea(pm, pd, q[k], qd[k], qdd[k]) + np.array(EFFECTS["viscous_friction"]["b"]) * qd[k]
               + np.array(EFFECTS["coulomb_friction"]["c"]) * np.tanh(qd[k] / 0.01) + rotor * qdd[k])
        current = tau / gain + np.array(EFFECTS["current_offset"]["offset"])
        np.testing.assert_allclose(pred.current[k], current, rtol=1e-9, atol=1e-9)
        np.testing.assert_allclose(pred.H[k], pin.crba(pm, pd, q[k]) + np.diag(rotor), atol=1e-9)
    parts = pred.tau_inertial + pred.tau_coriolis + pred.tau_gravity + pred.tau_friction
    np.testing.assert_allclose(pred.tau, parts, atol=1e-9)
    np.testing.assert_allclose(pred.current, pred.tau / model.drive_gain, atol=1e-12)


def test_overlay_for_another_robot_is_refused(tmp_path) -> None:
    path = write_overlay(tmp_path / "ur5.yaml", "ur5", {"viscous_friction": {"b": [1.0] * 6}})
    with pytest.raises(ValueError, match="ur5"):
        make_model(path, "ur10e")
    assert make_model(path, "ur5").robot == "ur5"


def test_one_short_run_gives_an_identified_model_on_real_data(tmp_path, capsys) -> None:
    """diagnose --write-overlay on the bundled 25 s identification slice, then replay / evaluate the
    held-out bundled run with that overlay: near the trained model's accuracy, collision detection
    on and quiet (the nominal model: R2 0.36, and 44 % of samples flagged when forced on)."""
    from delan_ros.cli import main

    bags = resource_dir("bags")
    overlay = tmp_path / "unit.yaml"
    assert main(["diagnose", str(bags / "ur10e_identification_slice.mcap"), "--robot", "ur10e",
                 "--report", str(tmp_path / "d.json"), "--write-overlay", str(overlay)]) == 0
    test_bag = str(bags / "ur10e_test_same_slice.mcap")
    assert main(["replay", test_bag, "--model", str(overlay), "--out", str(tmp_path / "o.mcap"),
                 "--report", str(tmp_path / "r.json"), "--outputs-only"]) == 0
    report = json.loads((tmp_path / "r.json").read_text())
    assert report["r2_mean"] > 0.98, report["r2"]
    assert report["collision"]["detection"] == "on" and "warnings" not in report
    assert report["collision"]["samples_flagged"] < 0.01 * report["samples"]
    assert main(["evaluate", str(overlay), test_bag, "--report", str(tmp_path / "e.json")]) == 0
    assert json.loads((tmp_path / "e.json").read_text())["r2_mean"] > 0.98
    capsys.readouterr()
