"""Randomized diagnosis cases on the independent generator (:mod:`indgen`) and their scoring.

Shared by the CI sample (``test_random.py``) and the benchmark (``bench/bench_diagnose_random.py``).
A case is right when diagnose reports exactly the hidden effects, each on exactly its joints
(shared effects: every joint it moves by > 5 noise std, none it moves by < 0.1 noise std), every
parameter within 25 %, at least half of the held-out error above the noise floor removed, and
nothing else.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from . import indgen

SINGLE = ("viscous_friction", "coulomb_friction", "asymmetric_coulomb", "stribeck", "rotor_inertia",
          "payload", "drive_gain_error", "current_offset", "time_delay", "gravity_tilt")
#: Drawn in place of one hidden effect in about one case in ten (its own random stream, so the
#: other cases of a seed are those of the suite before it was added).
MEMORY = "friction_memory"
MEMORY_SHARE = 0.1
#: Effects that cannot be hidden together (they are the same term, or one contains the other).
EXCLUSIVE = [{"coulomb_friction", "asymmetric_coulomb", "stribeck", MEMORY}]
#: Parameters scored against the truth (the others reported only): the Dahl length x0 of
#: friction memory is searched on a 3 % grid and matters little where the joint travels far.
UNSCORED = {MEMORY: ("x0",)}
ROBOTS = ("ur10e", "ur5")
RATES = (100.0, 125.0, 500.0)
TOL = 0.25


@dataclass
class Case:
    seed: int
    robot: str
    effects: tuple[str, ...]
    family: str
    rate: float
    coloured: bool
    noise: float = 0.02
    duration: float = 60.0
    params: dict[str, dict[str, Any]] = field(default_factory=dict)
    joints: dict[str, list[int] | None] = field(default_factory=dict)

    @property
    def label(self) -> str:
        return "+".join(self.effects) or "clean"


def _compatible(names: tuple[str, ...]) -> bool:
    return all(len(group & set(names)) <= 1 for group in EXCLUSIVE)


def make_case(seed: int, size: int | None = None, robot: str | None = None) -> Case:
    """A random case: ``size`` hidden effects (0-3; None: random), robot, trajectory, rate, noise."""
    rng = np.random.default_rng(seed)
    size = int(rng.choice([0, 1, 1, 2, 2, 3])) if size is None else size
    while True:
        names = tuple(sorted(rng.choice(SINGLE, size, replace=False))) if size else ()
        if _compatible(names):
            break
    memory_rng = np.random.default_rng([seed, 19])
    if names and memory_rng.random() < MEMORY_SHARE:
        friction = [n for n in names if n in EXCLUSIVE[0]]
        out = friction[0] if friction else names[int(memory_rng.integers(len(names)))]
        names = tuple(sorted(set(names) - {out} | {MEMORY}))
    drawn = str(rng.choice(ROBOTS))
    robot = robot or drawn
    rate = float(rng.choice(RATES))
    case = Case(seed=seed, robot=robot, effects=names, family=str(rng.choice(["fourier", "ptp"])),
                rate=rate, coloured=bool(rng.random() < 0.3),
                duration=30.0 if rate == 500.0 else 60.0)
    probe = indgen.record(robot, {}, seed, rate=case.rate, duration=case.duration,
                          family=case.family, noise=case.noise, coloured=case.coloured)
    for name in names:
        case.params[name], case.joints[name] = indgen.random_effect(
            name, memory_rng if name == MEMORY else rng, robot, probe, case.noise)
    return case


def record(case: Case) -> indgen.Recording:
    return indgen.record(case.robot, case.params, case.seed, rate=case.rate, duration=case.duration,
                         family=case.family, noise=case.noise, coloured=case.coloured)


def param_errors(name: str, found: dict, true: dict, joints: list[int], gain: np.ndarray
                 ) -> dict[str, float]:
    """Relative error of each parameter against the truth (on the affected joints)."""
    errors = {}
    if name == "drive_gain_error":
        shift_true = np.asarray(true["gain"]) - gain
        shift_found = np.asarray(found["gain"]) - gain
        errors["gain"] = float(np.max(np.abs(shift_found - shift_true)[joints]
                                      / np.abs(shift_true)[joints]))
    elif name == "payload":
        errors["mass"] = abs(found["mass"] - true["mass"]) / true["mass"]
    elif name == "gravity_tilt":
        def rotvec(p):
            return np.asarray(p["axis"]) / np.linalg.norm(p["axis"]) * p["angle_rad"]
        errors["tilt"] = float(np.linalg.norm(rotvec(found) - rotvec(true)) / true["angle_rad"])
    else:
        for key, value in true.items():
            if key in UNSCORED.get(name, ()):
                continue
            value = np.asarray(value, dtype=float)
            got = np.asarray(found[key], dtype=float)
            if value.size == 6:
                errors[key] = float(np.max(np.abs(got - value)[joints] / np.abs(value)[joints]))
            else:
                errors[key] = float(abs(got - value) / abs(value))
    return errors


def shared_joints(case: Case, rec: indgen.Recording, name: str) -> tuple[set[int], set[int]]:
    """(joints that must be reported, joints that may be) for a shared effect: those where the
    currents with every hidden effect differ from those without this one by > 5 / > 0.1 noise std."""
    rest = {k: v for k, v in case.params.items() if k != name}
    without = indgen.record(case.robot, rest, case.seed, rate=case.rate, duration=case.duration,
                            family=case.family, noise=case.noise, coloured=case.coloured)
    rms = np.sqrt(np.mean((rec.clean - without.clean) ** 2, axis=0))
    return (set(np.flatnonzero(rms > 5 * case.noise).tolist()),
            set(np.flatnonzero(rms > 0.1 * case.noise).tolist()))


def score(case: Case, rec: indgen.Recording, result: Any) -> dict[str, Any]:
    """Right / spurious / missed / parameter errors of one diagnosis."""
    found = {f.effect: f for f in result.findings}
    gain = indgen.Arm(case.robot, {}).gain
    out: dict[str, Any] = {"case": case.label, "seed": case.seed, "robot": case.robot,
                           "rate": case.rate, "family": case.family, "coloured": case.coloured,
                           "found": sorted(found), "spurious": sorted(set(found) - set(case.effects)),
                           "missed": sorted(set(case.effects) - set(found)), "joints_wrong": [],
                           "param_error": {}, "problems": []}
    for name in case.effects:
        if name not in found:
            continue
        joints = case.joints[name]
        if joints is None:
            must, may = shared_joints(case, rec, name)
            if not must <= set(found[name].joints) <= may:
                out["joints_wrong"].append(name)
            check = sorted(must)
        else:
            if found[name].joints != joints:
                out["joints_wrong"].append(name)
            check = joints
        errs = param_errors(name, found[name].parameters, case.params[name], check or [0], gain)
        out["param_error"][name] = max(errs.values()) if errs else 0.0
    test = result.split.test
    meas = rec.data.current[test]
    var = case.noise ** 2
    before = np.mean((result.pred_simulation[test] - meas) ** 2, axis=0) - var
    after = np.mean((result.pred_extended[test] - meas) ** 2, axis=0) - var
    affected = indgen.effect_rms(rec) > 2 * case.noise
    removed = 1.0 - float(np.sum(np.maximum(after[affected], 0))) / max(
        float(np.sum(np.maximum(before[affected], 0))), 1e-300) if affected.any() else 1.0
    out["removed"] = removed
    out["data_problems"] = len(getattr(result, "data_problems", []) or [])
    out["right"] = bool(not out["spurious"] and not out["missed"] and not out["joints_wrong"]
                        and all(e <= TOL for e in out["param_error"].values())
                        and removed >= 0.5 and not out["data_problems"])
    return out
