"""Bad output paths (issue 23 points 1, 9, 11): a character device, a FIFO or ``-`` is written into,
never replaced; a folder is refused with one line; a full disk leaves the old file as it was and
no temporary; temporaries of a killed writer are cleaned by the next write."""

from __future__ import annotations

import errno
import json
import os
import stat
import subprocess
import sys
import threading
from pathlib import Path

import pytest

from delan_ros.cli import main
from delan_ros.data.bags import write_recording
from delan_ros.data.recording import Recording
from delan_ros.estimation.contacts import synthesize
from delan_ros.resources import resource_dir
from delan_ros.robot.model import load_robot

MODEL = resource_dir("trained_models") / "ur10e_delan_motor.pt"


@pytest.fixture(scope="module")
def bag(tmp_path_factory) -> Path:
    d = synthesize(load_robot("ur10e"), 1.5, n_contacts=1, force_n=20.0, contact_s=0.3,
                   quiet_s=0.8, seed=3)
    path = tmp_path_factory.mktemp("bad_paths") / "run.mcap"
    write_recording(path, Recording(stamps=d.stamps, q=d.q, qd=d.qd, current=d.current))
    return path


#: verb -> argv writing its output to TARGET (the output under test) from the bag BAG
WRITERS = {
    "diagnose --report": ["diagnose", "BAG", "--robot", "ur10e", "--report", "TARGET"],
    "replay --report": ["replay", "BAG", "--model", "nominal", "--out", "OUT/r.mcap",
                        "--report", "TARGET"],
    "replay --out": ["replay", "BAG", "--model", "nominal", "--out", "TARGET"],
    "evaluate --report": ["evaluate", str(MODEL), "BAG", "--report", "TARGET"],
    "train --out": ["train", "BAG", "--model", "ffnn", "--robot", "ur10e", "--out", "TARGET",
                    "--epochs", "1", "--prior-steps", "0", "--no-progress"],
}


def _argv(verb: str, bag: Path, target: Path | str, out: Path) -> list[str]:
    fill = {"BAG": str(bag), "TARGET": str(target)}
    return [fill.get(a, a.replace("OUT", str(out))) for a in WRITERS[verb]]


def _mknod_null(path: Path) -> Path:
    """A character device like /dev/null (1, 3) at ``path`` (needs root)."""
    if os.geteuid() != 0:
        pytest.skip("mknod of a character device needs root")
    try:
        os.mknod(path, stat.S_IFCHR | 0o666, os.makedev(1, 3))
    except PermissionError:
        pytest.skip("no CAP_MKNOD here")
    return path


def _leftovers(folder: Path, name: str) -> list[Path]:
    """Files beside ``name`` that a writer made (temporaries, name.md), not the name itself."""
    return sorted(p for p in folder.iterdir() if p.name != name and p.name.startswith(
        (f".{name}", Path(name).stem)))


#: (verb, target kind); ``evaluate`` already wrote straight into a device or a FIFO, ``train``:
#: its folder is refused before the training
TARGETS = [(verb, kind) for kind in ("char_device", "fifo", "folder") for verb in WRITERS
           if not (verb.split()[0] in ("evaluate", "train") and kind != "folder")]


@pytest.mark.parametrize("verb,kind", TARGETS, ids=[f"{k}-{v}" for v, k in TARGETS])
def test_special_and_folder_targets(verb, kind, bag, tmp_path, capsys) -> None:
    folder = tmp_path / "target"
    folder.mkdir()
    target = folder / "fn"
    got: list[bytes] = []
    reader = None
    if kind == "char_device":
        _mknod_null(target)
    elif kind == "fifo":
        os.mkfifo(target)

        def read() -> None:
            with open(target, "rb") as stream:
                got.append(stream.read())

        reader = threading.Thread(target=read, daemon=True)
        reader.start()
    else:
        target.mkdir()
        (target / "keep.txt").write_text("mine")
    code = main(_argv(verb, bag, target, tmp_path))
    err = capsys.readouterr().err.strip()
    if reader is not None:
        reader.join(timeout=60)
        if reader.is_alive():  # nothing was written: let the reader go
            os.close(os.open(target, os.O_WRONLY | os.O_NONBLOCK))
            reader.join(timeout=5)
    mode = os.lstat(target).st_mode
    if kind == "folder":
        assert code == 1 and err == f"ERROR: cannot write {target}: it is a folder"
        assert stat.S_ISDIR(mode) and [p.name for p in target.iterdir()] == ["keep.txt"]
    else:
        assert code == 0, err
        assert (stat.S_ISCHR if kind == "char_device" else stat.S_ISFIFO)(mode)  # not replaced
        if kind == "fifo":
            data = got[0]
            if verb.endswith("--out"):
                assert data[:8] == b"\x89MCAP0\r\n"  # the bag went into the FIFO
            else:
                assert json.loads(data)["samples"] > 0  # the whole report went in
    assert _leftovers(folder, "fn") == []  # no fn.md, no temporary beside it


def test_report_to_stdout(bag, tmp_path, capsys, monkeypatch) -> None:
    monkeypatch.chdir(tmp_path)
    assert main(_argv("evaluate --report", bag, "-", tmp_path)) == 0
    out = capsys.readouterr().out
    assert '"r2_mean"' in out and not (tmp_path / "-").exists()
    assert main(_argv("diagnose --report", bag, "-", tmp_path)) == 0
    assert '"findings"' in capsys.readouterr().out
    assert sorted(p.name for p in tmp_path.iterdir()) == []  # neither "-" nor "-.md"


# -- a full disk: the old file stays valid, no temporary is left ---------------------------------
def _full_disk(monkeypatch, name: str, keep: int = 64) -> None:
    """Writes of files named ``name`` stop after ``keep`` characters with ENOSPC (as a full disk
    does); other writes go through."""
    real = Path.write_text

    def write_text(self, data, encoding=None, errors=None, newline=None):
        if self.name != name:
            return real(self, data, encoding=encoding, errors=errors, newline=newline)
        with open(self, "w", encoding=encoding or "utf-8") as stream:
            stream.write(data[:keep])
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(self))

    monkeypatch.setattr(Path, "write_text", write_text)


#: (case, argv with BAG / DIR, the file that must survive)
FULL_DISK = [
    ("evaluate report", ["evaluate", str(MODEL), "BAG", "--report", "DIR/r.json"], "r.json"),
    ("diagnose report", ["diagnose", "BAG", "--robot", "ur10e", "--report", "DIR/d.json"], "d.json"),
    ("diagnose REPORT.md", ["diagnose", "BAG", "--robot", "ur10e", "--report", "DIR/d.json"], "d.md"),
    ("simulate truth", ["simulate", "--robot", "ur10e", "--duration", "0.4", "--rate", "100",
                        "--out", "DIR", "--no-progress"], "truth.json"),
    ("bench report", ["bench", "--models", "ffnn", "--seconds", "0.01", "--no-training",
                      "--report", "DIR/b.json"], "b.json"),
]


@pytest.mark.parametrize("case,argv,name", FULL_DISK, ids=[c[0] for c in FULL_DISK])
def test_full_disk_leaves_the_old_file(case, argv, name, bag, tmp_path, monkeypatch, capsys) -> None:
    old = tmp_path / name
    old.write_text(json.dumps({"old": "valid"}) + "\n")
    _full_disk(monkeypatch, name)
    code = main([a.replace("BAG", str(bag)).replace("DIR", str(tmp_path)) for a in argv])
    err = capsys.readouterr().err.strip()
    assert code == 1 and err.startswith("ERROR:") and len(err.splitlines()) == 1
    assert json.loads(old.read_text()) == {"old": "valid"}  # untouched
    assert list(tmp_path.rglob(".*")) == []  # no temporary left


# -- temporaries of a killed writer ---------------------------------------------------------------
def test_temporaries_of_a_killed_writer_are_cleaned(bag, tmp_path) -> None:
    target = tmp_path / "r.json"
    writer = ("import sys, time\nfrom delan_ros.data.outputs import staged\n"
              "with staged(sys.argv[1]) as tmp:\n    tmp.write_text('half')\n"
              "    print('writing', flush=True)\n    time.sleep(120)\n")
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(Path(__file__).parents[1])] + sys.path))
    child = subprocess.Popen([sys.executable, "-c", writer, str(target)], stdout=subprocess.PIPE,
                             env=env, text=True)
    assert child.stdout.readline().strip() == "writing"
    child.kill()  # SIGKILL: no cleanup of its own
    child.wait(timeout=30)
    left = list(tmp_path.glob(".r.json.*"))
    assert left and not target.exists()
    live = tmp_path / left[0].name.replace(f"-{child.pid}-", f"-{os.getpid()}-")
    live.mkdir()  # a temporary of a live process (this one) is never touched
    assert main(["replay", str(bag), "--model", "nominal", "--out", str(tmp_path / "o.mcap"),
                 "--report", str(target)]) == 0
    assert json.loads(target.read_text())["samples"] > 0
    assert list(tmp_path.glob(".r.json.*")) == [live]
