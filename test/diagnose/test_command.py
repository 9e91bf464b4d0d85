"""``delan diagnose`` end to end: bag in, report (CONTRACT section 5), markdown, plots, overlay."""

from __future__ import annotations

import json

import numpy as np
import pytest

from delan_ros.cli import main
from delan_ros.data.bags import write_recording
from delan_ros.data.recording import Recording
from delan_ros.diagnose import diagnose
from delan_ros.sim.overlay import load_overlay
from delan_ros.diagnose.report import compare_learned, report_dict
from delan_ros.models.inference import NominalModel
from delan_ros.robot import load_robot
from delan_ros.sim.effects import apply_effects

from .simdata import multisine, simulate

EFFECTS = {"viscous_friction": {"b": [9.0, 8.0, 5.0, 2.0, 1.5, 1.5]},
           "coulomb_friction": {"c": [6.0, 7.0, 4.0, 2.0, 1.8, 1.6]}}


@pytest.fixture(scope="module")
def robot():
    return load_robot("ur10e")


@pytest.fixture(scope="module")
def bag(robot, tmp_path_factory):
    """A bag of a simulated run with joint friction (accelerations left to the data layer)."""
    stamps, q, qd, qdd = multisine(8101, duration=60.0)
    rng = np.random.default_rng(8102)
    current = apply_effects(robot, q, qd, qdd, EFFECTS) + rng.normal(0, 0.01, q.shape)
    path = tmp_path_factory.mktemp("bags") / "friction.mcap"
    write_recording(path, Recording(stamps=stamps + 10**18, q=q, qd=qd, current=current))
    return path


def test_command_writes_report_plots_and_overlay(bag, tmp_path, capsys):
    report, plots, overlay = tmp_path / "r.json", tmp_path / "plots", tmp_path / "ext.yaml"
    code = main(["diagnose", str(bag), "--robot", "ur10e", "--report", str(report),
                 "--plots", str(plots), "--write-overlay", str(overlay)])
    assert code == 0
    out = json.loads(report.read_text())
    assert out["robot"] == "ur10e" and out["samples"] == 6000
    for key in ("simulation", "extended"):
        assert len(out[key]["nmse"]) == 6 and len(out[key]["r2"]) == 6
    names = [f["effect"] for f in out["findings"]]
    assert {"viscous_friction", "coulomb_friction"} <= set(names), names
    for f in out["findings"]:
        assert set(f) >= {"effect", "joints", "parameters", "nmse_before", "nmse_after"}
        assert len(f["nmse_before"]) == 6 and len(f["nmse_after"]) == 6
        for value in f["parameters"].values():
            assert isinstance(value, (float, list))
    viscous = next(f for f in out["findings"] if f["effect"] == "viscous_friction")
    np.testing.assert_allclose(viscous["parameters"]["b"], EFFECTS["viscous_friction"]["b"],
                               rtol=0.2)
    assert np.mean(out["extended"]["r2"]) > 0.99 > np.mean(out["simulation"]["r2"])
    assert "viscous_friction" in report.with_suffix(".md").read_text()
    assert "What the simulation gets wrong" in capsys.readouterr().out
    for name in ("residual_vs_velocity", "residual_vs_time", "residual_vs_state",
                 "nmse_before_after"):
        assert (plots / f"{name}.png").stat().st_size > 5000
    assert {"viscous_friction", "coulomb_friction"} <= set(load_overlay(overlay, "ur10e"))

    # the same recording against its own extended model: nothing left to report
    again = tmp_path / "again.json"
    assert main(["diagnose", str(bag), "--robot", "ur10e", "--report", str(again),
                 "--extends", str(overlay)]) == 0
    assert json.loads(again.read_text())["findings"] == []


def test_bad_inputs_give_one_error_line(bag, tmp_path, capsys):
    bad = tmp_path / "bad.yaml"
    bad.write_text("robot: ur5\neffects: {}\n")
    assert main(["diagnose", str(bag), "--robot", "ur10e", "--report", str(tmp_path / "r.json"),
                 "--extends", str(bad)]) == 1
    err = capsys.readouterr().err
    assert err.startswith("ERROR:") and "ur5" in err
    not_a_bag = tmp_path / "x.mcap"
    not_a_bag.write_bytes(b"garbage")
    assert main(["diagnose", str(not_a_bag), "--robot", "ur10e",
                 "--report", str(tmp_path / "r.json")]) == 1
    assert capsys.readouterr().err.startswith("ERROR:")
    assert not (tmp_path / "r.json").exists()


class TruthModel(NominalModel):
    """A stand-in learned model that knows the simulated friction (to size the comparison)."""

    def predict(self, q, qd, qdd, wrench=None):
        pred = super().predict(q, qd, qdd, wrench)
        pred.current = apply_effects(self.robot_model, q, qd, qdd, EFFECTS)
        return pred


def test_learned_model_comparison_splits_the_gap(robot):
    data = simulate(robot, EFFECTS, 8123, noise=0.01)
    dg = diagnose(robot, data)
    model = TruthModel(robot)
    compare_learned(dg, model)
    learned = report_dict(dg)["learned_model"]
    assert learned["gap_nmse"] > 0.05
    assert learned["physics_share"] == pytest.approx(1.0, abs=0.02)
    assert abs(learned["network_adds_nmse"]) < 1e-3


def test_residual_analysis_points_at_the_cause(robot):
    """The residual of the nominal model correlates with what is missing: velocity for friction,
    the wrench torque for an unmodelled contact."""
    from delan_ros.diagnose.residuals import residual_summary
    from delan_ros.sim.effects import rigid_body_torque

    for effects, key, sign in (({"viscous_friction": {"b": 6.0}}, "velocity", 1.0),
                               ({"external_wrench": {}}, "wrench_torque", -1.0)):
        data = simulate(robot, effects, 8141, noise=0.01, wrench=True)
        nominal = apply_effects(robot, data.q, data.qd, data.qdd, {})
        tau_rb = rigid_body_torque(robot, data.q, data.qd, data.qdd)
        rows = residual_summary(data, nominal, tau_rb, robot.wrench_torque_batch(data.q, data.wrench))
        assert len(rows) == 6
        for j in (0, 1, 2):
            corr = rows[j]["correlation"]
            assert sign * corr[key] > 0.8, (key, j, corr)  # motor works against the environment
            other = "wrench_torque" if key == "velocity" else "velocity"
            assert abs(corr[other]) < 0.5
        if key == "velocity":
            shape = rows[1]["friction_shape"]
            assert shape["mean_residual"][-1] > 0 > shape["mean_residual"][0]  # rises with qd
