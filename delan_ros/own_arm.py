"""The own-arm chain on the RTDE fixture, as a user runs it on a real arm (docs/own-arm.md).

``delan excite`` (an identification run and a shorter check run with another seed) -> the RTDE
fixture plays a *simulated unit* along each (the simulator's motor effects with friction unlike the
nominal model's none and unlike the preset's, sensor noise) -> ``delan rtde-record`` (the real
ur_rtde client on loopback) -> ``delan train`` on the identification run -> ``delan replay`` on the
check run, never seen in training: its R² is the held-out score. Every step goes through
``delan <verb>`` (:func:`delan_ros.cli.main`); used by the CI test and ``bench/bench_own_arm.py``. It
drives the CLI, so it is the top layer of the package (test/test_import_graph.py).
"""

from __future__ import annotations

import contextlib
import io
import json
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

# The simulated unit: the realistic preset (paper Eq. 8 friction, rotor inertia, current offset,
# noise) with its own viscous and Coulomb friction, about 3-5x the preset's and none in the nominal model.
UNIT_EFFECTS: dict[str, dict[str, list[float]]] = {
    "viscous_friction": {"b": [0.9, 1.2, 0.6, 0.25, 0.25, 0.2]},
    "coulomb_friction": {"c": [4.0, 5.0, 3.0, 1.2, 1.0, 0.9]},
}


@dataclass
class ChainConfig:
    """Sizes of one chain run.

    Attributes:
        robot: robot name.
        train_s, check_s: seconds of the identification and the check excitation.
        block_s: seconds of each Fourier block; ramp_speed: peak speed of the slow start and stop.
        model: model name of ``delan train``; epochs, prior_steps, max_minutes: its options (None:
            its defaults).
        seed: excitation seed of the identification run (the check run uses seed + 1).
        noise: the unit's sensor noise (the realistic preset's); off, the held-out R² measures the
            model's error alone.
    """

    robot: str = "ur10e"
    train_s: float = 600.0
    check_s: float = 120.0
    block_s: float = 20.0
    ramp_speed: float = 0.25
    model: str = "delan-motor"
    epochs: int | None = None
    prior_steps: int | None = None
    max_minutes: float | None = None
    seed: int = 0
    noise: bool = True


def cli(argv: list[str]) -> tuple[int, str]:
    """Run ``delan <argv>`` in this process; (exit code, stdout)."""
    from delan_ros.cli import main

    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        code = main(argv)
    return code, out.getvalue()


def _step(log: Callable[[str], None], argv: list[str]) -> str:
    started = time.monotonic()
    code, text = cli(argv)
    log(f"$ delan {' '.join(argv)}  [{time.monotonic() - started:.1f} s]\n{text.rstrip()}")
    if code != 0:
        raise RuntimeError(f"delan {argv[0]} failed with exit code {code}")
    return text


def unit_effect_args() -> list[str]:
    """``--effect`` options of ``delan rtde-serve`` describing :data:`UNIT_EFFECTS`."""
    args = []
    for name, params in UNIT_EFFECTS.items():
        args += ["--effect", name + ":" + ";".join(f"{k}={','.join(map(str, v))}"
                                                    for k, v in params.items())]
    return args


def unit_source(trajectory: Path, robot: str, seed: int, noise: bool = True) -> Any:
    """The simulated unit along ``trajectory`` as the fixture serves it (a StreamSource)."""
    from delan_ros.rtde.source import StreamSource

    return StreamSource.from_trajectory(trajectory, robot, effects=UNIT_EFFECTS, seed=seed,
                                        noise=noise)


def noise_ceiling(trajectory: Path, robot: str, seed: int) -> float:
    """Mean R² of the unit's noise-free currents against the noisy ones it serves: the best any
    model can score on that run."""
    import numpy as np

    from delan_ros.metrics import r2

    noisy = unit_source(trajectory, robot, seed).columns["actual_current"]
    clean = unit_source(trajectory, robot, seed, noise=False).columns["actual_current"]
    return float(np.mean(r2(noisy, clean)))


def record_on_fixture(trajectory: Path, robot: str, out: Path, seconds: float, seed: int,
                      log: Callable[[str], None], noise: bool = True) -> str:
    """Serve the simulated unit along ``trajectory`` on a loopback RTDE server; record it."""
    from delan_ros.rtde.fixture import ServerProcess, free_loopback_host

    source = unit_source(trajectory, robot, seed, noise)
    for attempt in range(5):  # another process may take the free address first
        host = free_loopback_host()
        server = ServerProcess(source, host, max_lifetime=seconds + 120.0)
        try:
            server.start()
            break
        except OSError:
            if attempt == 4:
                raise
            time.sleep(0.5)
    log(f"(fixture) delan rtde-serve --trajectory {trajectory} --robot {robot} "
        + " ".join(unit_effect_args()) + f" --seed {seed}" + ("" if noise else " --no-noise")
        + f"  on {host}:30004")
    try:
        return _step(log, ["rtde-record", host, "--out", str(out), "--duration", f"{seconds:g}",
                           "--robot", robot])
    finally:
        server.close()


def r2_of(report: Path) -> float:
    return float(json.loads(report.read_text())["r2_mean"])


def run_chain(work: Path, config: ChainConfig, log: Callable[[str], None] = print) -> dict[str, Any]:
    """Run the whole chain in ``work``; returns the files and the R² of every step."""
    work.mkdir(parents=True, exist_ok=True)
    c = config
    runs = {"train": (c.train_s, c.seed), "check": (c.check_s, c.seed + 1)}
    bags: dict[str, Path] = {}
    recorded: dict[str, str] = {}
    for name, (seconds, seed) in runs.items():
        folder = work / f"excite_{name}"
        _step(log, ["excite", "--robot", c.robot, "--duration", f"{seconds:g}", "--seed", str(seed),
                    "--block", f"{c.block_s:g}", "--ramp-speed", f"{c.ramp_speed:g}",
                    "--out", str(folder), "--no-progress"])
        bags[name] = work / f"{name}.mcap"
        recorded[name] = record_on_fixture(folder / "excite_trajectory.yaml", c.robot, bags[name],
                                           seconds, seed=100 + seed, log=log,
                                           noise=c.noise).strip()
    model = work / f"{c.robot}_{c.model}.pt"
    argv = ["train", str(bags["train"]), "--model", c.model, "--robot", c.robot, "--out", str(model),
            "--no-progress"]
    for flag, value in (("--epochs", c.epochs), ("--prior-steps", c.prior_steps),
                        ("--max-minutes", c.max_minutes)):
        if value is not None:
            argv += [flag, str(value)]
    started = time.monotonic()
    train_text = _step(log, argv)
    train_s = time.monotonic() - started
    result: dict[str, Any] = {"model": str(model), "bags": {k: str(v) for k, v in bags.items()},
                              "recorded": recorded, "train_seconds": train_s,
                              "train_output": train_text.strip()}
    if c.noise:
        result["r2_noise_ceiling"] = noise_ceiling(work / "excite_check" / "excite_trajectory.yaml",
                                                   c.robot, 100 + c.seed + 1)
        log(f"noise ceiling of the check run (noise-free currents vs served): "
            f"{result['r2_noise_ceiling']:.4f}")
    for name, model_arg in (("held_out", str(model)), ("nominal_held_out", "nominal")):
        report = work / f"replay_{name}.json"
        _step(log, ["replay", str(bags["check"]), "--model", model_arg, "--out",
                    str(work / f"replay_{name}.mcap"), "--report", str(report), "--robot", c.robot,
                    "--outputs-only"])
        result[f"r2_{name}"] = r2_of(report)
        log(f"held-out R2 ({'trained model' if name == 'held_out' else 'nominal model'}): "
            f"{result[f'r2_{name}']:.4f}")
    return result
