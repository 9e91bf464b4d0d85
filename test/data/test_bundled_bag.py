"""The bundled real-data bag is readable without ../shared and equals its source rows."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from delan_ros.data.bags import read_bag, read_bag_metadata
from delan_ros.data.datasets import dataset_from_recordings
from delan_ros.data.importers import import_csv, select_lines
from delan_ros.resources import resource_dir

BAG = "ur10e_identification_slice.mcap"
# bundled bag -> its source CSV in shared/data/ur10e_real (all are lines 1001-3500)
SOURCES = {BAG: "ur-20_02_12-50sec_12harm.csv",
           "ur10e_test_same_slice.mcap": "ur-20_02_19_14harm50sec.csv"}


@pytest.mark.parametrize("bag", sorted(SOURCES))
def test_bundled_bag_reads(bag: str) -> None:
    rec = read_bag(resource_dir("bags") / bag, "ur10e")
    assert len(rec) == 2500 and abs(rec.rate_hz - 100.0) < 1.0 and 26 < rec.t[-1] < 27
    assert set(rec.extras) == {"target_current", "target_moment"}
    assert rec.meta["current_source"] == "/motor_currents"
    # a real excitation run: every joint moves, currents are a few amperes
    assert np.all(np.ptp(rec.q, axis=0) > 0.5) and np.all(np.abs(rec.current).max(axis=0) < 30)
    ds = dataset_from_recordings([rec], robot="ur10e", resample_hz=50)
    assert abs(len(ds) - 50 * rec.t[-1]) < 2 and np.abs(ds.qdd).max() < 5.0


@pytest.mark.parametrize("bag", sorted(SOURCES))
def test_bundled_bag_records_its_robot(bag: str) -> None:
    """Issue 20.3: the bundled bags did not say they are a UR10e's, so a UR5e model ran on them
    without a word (R2 0.58, 80.8 % flagged)."""
    path = resource_dir("bags") / bag
    assert read_bag_metadata(path) == {"robot": "ur10e"}
    assert read_bag(path).bag_metadata == {"robot": "ur10e"}


@pytest.mark.parametrize("bag", sorted(SOURCES))
def test_bundled_bag_equals_its_source_rows(ur10e_real: Path, bag: str) -> None:
    src = ur10e_real / "identification_data" / SOURCES[bag]
    want = select_lines(import_csv(src, "ur10e")[0], 1001, 3500)
    got = read_bag(resource_dir("bags") / bag, "ur10e")
    for key in ("stamps", "q", "qd", "current"):
        assert np.array_equal(getattr(got, key), getattr(want, key)), key
    assert np.array_equal(got.extras["target_moment"], want.extras["target_moment"])
