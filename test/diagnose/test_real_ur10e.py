"""On the real UR10e recordings: friction on every joint, and the payload (2.6-2.8 kg) with --extends."""

from __future__ import annotations

import pytest

from delan_ros.diagnose.command import run_diagnose
from delan_ros.sim.overlay import load_overlay

FRICTION = {"viscous_friction", "coulomb_friction", "stribeck", "asymmetric_coulomb"}


@pytest.fixture(scope="module")
def unloaded(ur10e_real, tmp_path_factory):
    """Diagnosis of the two 50 s runs without payload (test_same), and its overlay."""
    out = tmp_path_factory.mktemp("real")
    runs = [ur10e_real / "identification_data" / f"ur-20_02_19_{h}harm50sec.csv" for h in (14, 15)]
    report = run_diagnose(runs, "ur10e", report=out / "unloaded.json",
                          overlay_out=out / "unloaded.yaml").report
    return report, out / "unloaded.yaml"


def test_real_friction_on_every_joint(unloaded):
    report, _ = unloaded
    friction = [f for f in report["findings"] if f["effect"] in FRICTION]
    assert friction, [f["effect"] for f in report["findings"]]
    assert report["findings"][0]["effect"] in FRICTION
    assert set().union(*(f["joints"] for f in friction)) == set(range(6))
    assert "payload" not in {f["effect"] for f in report["findings"]}
    assert report["simulation"]["r2_mean"] < 0.5
    assert report["extended"]["r2_mean"] > 0.95


def test_real_payload_run_reports_the_payload(ur10e_real, unloaded, tmp_path):
    _, overlay = unloaded
    assert "payload" not in load_overlay(overlay, "ur10e")
    runs = [ur10e_real / "identification_data" / f"ur-20_02_19_{h}harm50secLoad.csv"
            for h in (14, 15)]
    report = run_diagnose(runs, "ur10e", report=tmp_path / "load.json", extends=overlay).report
    assert report["findings"][0]["effect"] == "payload"
    assert 2.5 <= report["findings"][0]["parameters"]["mass"] <= 2.9
    assert report["extended"]["r2_mean"] > report["simulation"]["r2_mean"]
