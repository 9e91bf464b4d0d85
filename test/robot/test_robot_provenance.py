"""Which robot the data is from: every bag writer records the robot type in the bag metadata, readers
return it, replay / evaluate / train / diagnose refuse a recorded mismatch with one ERROR line, and for
bags without it the gravity plausibility check refuses currents that clearly fit another type,
naming it."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import yaml

from delan_ros.cli import main
from delan_ros.data.bags import read_bag, read_bag_metadata, write_recording
from delan_ros.data.importers import import_csv
from delan_ros.data.datasets import check_recording_robot
from delan_ros.robot.plausibility import ImplausibleRobotError, RobotMismatchError, gravity_fits, slow_samples

ROOT = Path(__file__).resolve().parents[2]
UR10E_MODEL = ROOT / "trained_models" / "ur10e_delan_motor.pt"
UR10E_BAG = ROOT / "bags" / "ur10e_test_same_slice.mcap"


def _ur5e_csv(shared_dir: Path, name: str = "recorded_data.csv") -> Path:
    path = shared_dir / "data" / "ur5e_ft_real" / name
    if not path.exists():
        pytest.skip("no shared/data/ur5e_ft_real")
    return path


@pytest.fixture(scope="module")
def sim_bag(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("sim")
    assert main(["simulate", "--robot", "ur5e", "--out", str(out), "--duration", "1",
                 "--no-progress"]) == 0
    return next(out.glob("*.mcap"))


@pytest.mark.parametrize("fmt", ["mcap", "rosbag2-mcap", "rosbag2-sqlite3"])
def test_simulate_records_the_robot_in_every_format(tmp_path, fmt):
    assert main(["simulate", "--robot", "ur3e", "--out", str(tmp_path), "--duration", "0.2",
                 "--no-progress", "--format", fmt]) == 0
    bag = next(p for p in tmp_path.iterdir() if p.name.startswith("ur3e_"))
    assert read_bag_metadata(bag) == {"robot": "ur3e"}
    assert read_bag(bag, robot="ur3e").bag_metadata == {"robot": "ur3e"}
    if bag.is_dir():  # rosbag2's own place: metadata.yaml custom_data (ros2 bag info shows it)
        info = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
        assert info["custom_data"] == {"robot": "ur3e"}
    if bag.suffix == ".mcap" or fmt == "rosbag2-mcap":  # the MCAP metadata record "delan_ros"
        from mcap.reader import make_reader

        mcap_file = bag if bag.is_file() else next(bag.glob("*.mcap"))
        with open(mcap_file, "rb") as stream:
            records = {m.name: m.metadata for m in make_reader(stream).iter_metadata()}
        assert records["delan_ros"] == {"robot": "ur3e"}


@pytest.fixture
def anonymous_ur10e_bag(tmp_path) -> Path:
    """The bundled real UR10e bag rewritten without its robot (as an older or foreign recorder's)."""
    if not UR10E_BAG.exists():
        pytest.skip("no bundled bag")
    rec = read_bag(UR10E_BAG)
    rec.bag_metadata = {}
    return write_recording(tmp_path / "anonymous" / "ur10e.mcap", rec)


def test_bags_without_metadata_read_as_before(anonymous_ur10e_bag):
    rec = read_bag(anonymous_ur10e_bag)
    assert read_bag_metadata(anonymous_ur10e_bag) == {} and rec.bag_metadata == {}
    assert len(rec) == 2500


def _ur5_overlay(tmp_path: Path) -> Path:
    """A model of a UR5: its nominal model as an overlay without effects."""
    path = tmp_path / "ur5_model.yaml"
    path.write_text("robot: ur5\neffects: {}\n")
    return path


@pytest.mark.parametrize("verb", ["replay", "evaluate"])
@pytest.mark.parametrize("recorded", [True, False], ids=["bundled", "without_metadata"])
def test_a_ur5_model_on_the_ur10e_bag_is_refused(anonymous_ur10e_bag, tmp_path, capsys, verb,
                                                 recorded):
    """Issue 23.5: today's main runs a UR5 model on the bundled UR10e bag (evaluate R2 0.197, 96.8 %
    flagged, exit 0). Recorded robot: refused by the metadata; none recorded: by the dynamics fit
    of the excitation run (it has no slow samples)."""
    bag = UR10E_BAG if recorded else anonymous_ur10e_bag
    out = tmp_path / "out"
    if verb == "replay":
        argv = ["replay", str(bag), "--model", "nominal", "--robot", "ur5", "--out", str(out / "o.mcap"),
                "--report", str(out / "r.json")]
    else:
        argv = ["evaluate", str(_ur5_overlay(tmp_path)), str(bag), "--report", str(out / "r.json")]
    assert main(argv) != 0
    line = _one_error_line(capsys)
    assert ("recorded on a ur10e" if recorded else "not ur5:") in line, line
    if not recorded:
        assert "ur10e" in _named(line, "ur5"), line
    assert not out.exists()


def test_import_records_the_robot(shared_dir, tmp_path):
    out = tmp_path / "ur5e.mcap"
    assert main(["import", str(_ur5e_csv(shared_dir)), "--ur-type", "ur5e", "--out", str(out)]) == 0
    assert read_bag_metadata(out) == {"robot": "ur5e"}


@pytest.mark.realtime
def test_rtde_record_records_the_named_robot_only(tmp_path):
    from delan_ros.rtde.fixture import ServerProcess, free_loopback_host
    from delan_ros.rtde.record import record
    from delan_ros.rtde.source import StreamSource

    try:
        host = free_loopback_host()
    except OSError as error:
        pytest.skip(str(error))
    source = StreamSource.synthetic("ur5e", duration=1.0, rate_hz=500.0, seed=1)
    with ServerProcess(source, host, max_lifetime=60.0) as server:
        record(server.host, tmp_path / "named.mcap", duration=0.3, robot="ur5e")
        record(server.host, tmp_path / "unnamed.mcap", duration=0.3)
    assert read_bag_metadata(tmp_path / "named.mcap") == {"robot": "ur5e"}
    assert read_bag_metadata(tmp_path / "unnamed.mcap") == {}  # never a guessed default


def _one_error_line(capsys) -> str:
    err = capsys.readouterr().err.strip().splitlines()
    errors = [line for line in err if line.startswith("ERROR:")]
    assert len(errors) == 1, err
    return errors[0]


def test_replay_refuses_a_ur5e_bag_with_the_ur10e_model(sim_bag, tmp_path, capsys):
    """Today's main replays it: R2 far below zero, most samples flagged as collisions, no word."""
    if not UR10E_MODEL.exists():
        pytest.skip("no bundled model")
    out = tmp_path / "out.mcap"
    code = main(["replay", str(sim_bag), "--model", str(UR10E_MODEL), "--out", str(out)])
    assert code != 0 and not out.exists()
    line = _one_error_line(capsys)
    assert "recorded on a ur5e" in line and "ur10e" in line


@pytest.mark.parametrize("verb", ["evaluate", "train", "diagnose"])
def test_evaluate_train_diagnose_refuse_a_recorded_mismatch(sim_bag, tmp_path, capsys, verb):
    if verb == "evaluate":
        if not UR10E_MODEL.exists():
            pytest.skip("no bundled model")
        argv = ["evaluate", str(UR10E_MODEL), str(sim_bag), "--report", str(tmp_path / "r.json")]
    elif verb == "train":
        argv = ["train", str(sim_bag), "--model", "ffnn", "--robot", "ur10e", "--out", str(tmp_path / "m.pt")]
    else:
        argv = ["diagnose", str(sim_bag), "--robot", "ur10e", "--report", str(tmp_path / "d.json")]
    assert main(argv) != 0
    assert "recorded on a ur5e" in _one_error_line(capsys)
    assert not any(tmp_path.iterdir())  # nothing written


def test_a_matching_recorded_robot_passes(sim_bag):
    rec = read_bag(sim_bag, robot="ur5e")
    assert check_recording_robot(rec, "ur5e") is None
    with pytest.raises(RobotMismatchError, match="recorded on a ur5e"):
        check_recording_robot(rec, "ur10e")


def _strip_robot(rec):
    rec.meta.pop("robot", None)
    rec.bag_metadata = {}
    return rec


def test_real_ur5e_currents_without_metadata_are_refused(shared_dir, tmp_path, capsys):
    """A UR5e bag that does not record its robot (older delan_ros, another recorder), replayed with
    the UR10e model: refused with one error line naming the type the currents fit, nothing written."""
    if not UR10E_MODEL.exists():
        pytest.skip("no bundled model")
    rec, _ = import_csv(_ur5e_csv(shared_dir), "ur5e")
    bag = write_recording(tmp_path / "anonymous.mcap", _strip_robot(rec))
    assert read_bag_metadata(bag) == {}
    report = tmp_path / "r.json"
    assert main(["replay", str(bag), "--model", str(UR10E_MODEL), "--out", str(tmp_path / "o.mcap"),
                 "--report", str(report)]) != 0
    assert "these currents fit ur5e, not ur10e" in _one_error_line(capsys)
    assert not report.exists() and not (tmp_path / "o.mcap").exists()


def _warning(rec, stated) -> str | None:
    """The plausibility refusal's text (None when the recording passes)."""
    try:
        check_recording_robot(rec, stated)
    except ImplausibleRobotError as error:
        return str(error)
    return None


def _named(warning: str, stated: str) -> list[str]:
    """The types a refusal says the currents fit (those about as good as the best, best first)."""
    names, rest = warning.split("these currents fit ", 1)[1].split(", not ", 1)
    assert rest.startswith(stated + ":"), warning
    return names.split(" / ")


@pytest.mark.parametrize("name", ["recorded_data.csv", "Demonstraiton_of_trajectory_May_17_fast.csv",
                                  "Demonstraiton_of_trajectory_May_17_from_side_guesstimation.csv"])
def test_real_ur5e_gravity_fits_ur5e_best(shared_dir, name):
    rec, _ = import_csv(_ur5e_csv(shared_dir, name), "ur5e")
    idx = slow_samples(rec.qd)
    fits = gravity_fits(rec.q[idx], rec.current[idx])
    assert idx.size >= 100 and fits[0].robot == "ur5e", fits[:3]
    assert check_recording_robot(_strip_robot(rec), "ur5e") is None
    assert _named(_warning(rec, "ur10e"), "ur10e")[0] == "ur5e"


def test_real_ur10e_data_raises_no_false_alarm(ur10e_real):
    """Near-static poses and excitation runs of the real UR10e, stated as ur10e: no warning."""
    files = sorted((ur10e_real / "validation_data").glob("ur-20_01_17-p*.csv"))[:4]
    files += sorted((ur10e_real / "identification_data").glob("*.csv"))[:3]
    for path in files:
        rec, _ = import_csv(path, "ur10e")
        assert check_recording_robot(rec, "ur10e", path) is None, path.name


def test_simulated_types_are_told_apart(tmp_path):
    """Bags of the realistic preset (friction, noise, offsets) of four types, written by the simulator,
    stated as another type: the check names the simulated one (or says nothing), never a wrong one."""
    named = 0
    for robot, stated in (("ur5e", "ur10e"), ("ur10e", "ur3e"), ("ur20", "ur5e"), ("ur3", "ur10")):
        out = tmp_path / robot
        assert main(["simulate", "--robot", robot, "--out", str(out), "--duration", "4", "--preset",
                     "realistic", "--no-progress", "--seed", "3"]) == 0
        rec = _strip_robot(read_bag(next(out.glob("*.mcap")), robot=robot))
        assert check_recording_robot(rec, robot) is None
        warning = _warning(rec, stated)
        if warning is not None:
            assert robot in _named(warning, stated), warning
            named += 1
    assert named >= 3


def test_nominal_replay_takes_the_robot_the_bag_records(sim_bag, tmp_path, capsys):
    """No model to take the robot from: the bag's (a UR5e), not the default UR10e."""
    report = tmp_path / "r.json"
    assert main(["replay", str(sim_bag), "--model", "nominal", "--out", str(tmp_path / "o.mcap"),
                 "--report", str(report)]) == 0, capsys.readouterr().err
    assert json.loads(report.read_text())["robot"] == "ur5e"


def test_a_ur5e_model_on_the_bundled_bag_is_refused(tmp_path, capsys):
    """Issue 20.3: a UR5e model on the bundled UR10e bag ran without a word (R2 0.58, 80.8 %
    flagged); the bag now records its robot."""
    if not UR10E_BAG.exists():
        pytest.skip("no bundled bag")
    assert main(["replay", str(UR10E_BAG), "--model", "nominal", "--robot", "ur5e", "--out",
                 str(tmp_path / "o.mcap")]) == 1
    assert "recorded on a ur10e, but the model / --robot is ur5e" in _one_error_line(capsys)
