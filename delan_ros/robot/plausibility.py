"""Which UR type a recording is from: the robot recorded in the bag, else a gravity fit.

A bag written by delan_ros carries its robot type (bag metadata ``robot``, read back as
``Recording.bag_metadata``); using it with another robot's model is refused. For bags without it,
the measured currents at slow samples are compared with the nominal gravity currents
``g(q) / drive_gain`` of every known type; a recording that hardly stands still (an excitation run)
is compared with the full nominal dynamics ``rnea(q, qd, qdd) / drive_gain`` plus a fitted viscous
and Coulomb friction and offset per joint instead. When another type explains the currents clearly
better than the stated one (the model's robot or ``--robot``), :func:`~delan_ros.data.datasets.check_recording_robot`
refuses the recording, naming both.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from delan_ros.robot.params import KNOWN_ROBOTS, RobotParams, load_robot_params

SLOW_SPEED = 0.05  # [rad/s] every joint slower than this: currents are mostly gravity
MIN_SAMPLES = 20
MAX_SAMPLES = 400  # evenly spaced subset: the check stays cheap on long bags
LOADED_JOINTS = (1, 2, 3)  # shoulder, elbow, wrist 1 carry gravity on every UR
# rated payloads [kg] (Universal Robots' product specifications): the fit allows an unknown payload
# between none and this, so a loaded small arm does not pass for a bigger one
RATED_PAYLOAD = {"ur3": 3.0, "ur5": 5.0, "ur10": 10.0, "ur3e": 3.0, "ur5e": 5.0, "ur10e": 12.5,
                 "ur16e": 16.0, "ur20": 20.0, "ur30": 30.0}
CLEARLY_BETTER = 0.5  # another type's error below half the stated type's
AS_GOOD = 1.3  # types within this factor of the best error are named with it
STATED_FITS = 0.25  # the stated type fits (relative error below this): never warn
OTHER_FITS = 0.35  # the other type must fit this well too (data no type explains: no verdict)

_MODELS: dict[str, Any] = {}


class RobotMismatchError(ValueError):
    """The bag records another robot type than the model or ``--robot``."""


@dataclass(frozen=True)
class GravityFit:
    """How well one type's nominal gravity explains the slow-sample currents.

    error: RMS of (measured - g(q) / drive_gain) over the loaded joints, relative to the RMS of the
    measured currents there (0: exact; 1: no better than predicting zero), with ``payload``
    [kg] (a point mass on the flange, fitted within the type's rated payload) in g.
    """

    robot: str
    error: float
    payload: float = 0.0


class ImplausibleRobotError(RobotMismatchError):
    """The bag records no robot, and its currents clearly fit another type than the stated one."""


def _model(robot: str) -> Any:
    if robot not in _MODELS:
        from delan_ros.robot.model import load_robot

        _MODELS[robot] = load_robot(robot)
    return _MODELS[robot]


def slow_samples(qd: np.ndarray, max_speed: float = SLOW_SPEED, limit: int = MAX_SAMPLES) -> np.ndarray:
    """Indices of the samples where every joint moves slower than ``max_speed`` (at most ``limit``,
    evenly spaced)."""
    idx = np.flatnonzero(np.max(np.abs(qd), axis=1) < max_speed)
    if idx.size > limit:
        idx = idx[np.linspace(0, idx.size - 1, limit).astype(int)]
    return idx


def gravity_fits(q: np.ndarray, current: np.ndarray, robots: Sequence[str] = KNOWN_ROBOTS, *,
                 qd: np.ndarray | None = None, qdd: np.ndarray | None = None) -> list[GravityFit]:
    """Fit of each type's nominal gravity currents to ``current`` at the poses ``q``; best first.

    With ``qd`` and ``qdd`` (a moving arm) the full nominal dynamics is fitted instead, with a
    viscous, Coulomb and offset term per joint fitted on top (the friction the nominal model
    lacks); the error is then relative to the currents' spread about their mean.
    """
    joints = list(LOADED_JOINTS)
    measured = current[:, joints]
    moving = qd is not None and qdd is not None
    spread = measured - measured.mean(0) if moving else measured
    scale = float(np.sqrt(np.mean(spread ** 2)))
    if scale == 0.0:
        return []
    fits = []
    for robot in robots:
        model = _model(robot)
        gain = model.drive_gain[joints]
        nominal = model.rnea_batch(q, qd, qdd) if moving else model.gravity_batch(q)
        bare = nominal[:, joints] / gain
        # a 1 kg point mass at the flange: torque J_v^T (-g), the payload's column
        lift = np.einsum("nij,i->nj", model.jacobian_batch(q)[:, :3, :], -model.gravity_vector)
        unit = lift[:, joints] / gain
        rest = measured - bare
        if moving and qd is not None:
            fits.append(_friction_fit(robot, rest, unit, qd[:, joints], scale))
            continue
        mass = float(np.clip(np.sum(rest * unit) / max(float(np.sum(unit * unit)), 1e-12), 0.0,
                             RATED_PAYLOAD.get(robot, 0.0)))
        error = float(np.sqrt(np.mean((rest - mass * unit) ** 2))) / scale
        fits.append(GravityFit(robot, error, mass))
    return sorted(fits, key=lambda fit: fit.error)


def _friction_fit(robot: str, rest: np.ndarray, unit: np.ndarray, qd: np.ndarray,
                  scale: float) -> GravityFit:
    """Best payload (a grid within the rated one) with per-joint viscous, Coulomb and offset terms
    fitted by least squares to what the nominal dynamics leaves of the currents."""
    ones = np.ones(rest.shape[0])
    bases = [np.column_stack([qd[:, k], np.tanh(qd[:, k] / 0.01), ones]) for k in range(rest.shape[1])]
    best = GravityFit(robot, float("inf"))
    for mass in np.linspace(0.0, RATED_PAYLOAD.get(robot, 0.0), 11):
        left = rest - mass * unit
        sse = 0.0
        for k, basis in enumerate(bases):
            coef, *_ = np.linalg.lstsq(basis, left[:, k], rcond=None)
            sse += float(np.sum((left[:, k] - basis @ coef) ** 2))
        error = float(np.sqrt(sse / left.size)) / scale
        if error < best.error:
            best = GravityFit(robot, error, float(mass))
    return best


def plausibility_warning(q: np.ndarray, qd: np.ndarray, current: np.ndarray, stated: str,
                         qdd: np.ndarray | None = None) -> str | None:
    """A warning when another known type explains the currents clearly better than ``stated``;
    None when ``stated`` fits or nothing fits clearly better (:func:`better_fitting_robot`)."""
    found = better_fitting_robot(q, qd, current, stated, qdd)
    return found.warning if found else None


@dataclass(frozen=True)
class BetterFit:
    """Another known type explains the currents clearly better: ``robots`` (one, or several about as
    good: ``ur5 / ur5e``) and the one-line ``warning`` saying so."""

    robots: str
    warning: str


def better_fitting_robot(q: np.ndarray, qd: np.ndarray, current: np.ndarray, stated: str,
                         qdd: np.ndarray | None = None) -> BetterFit | None:
    """The :class:`BetterFit` when another known type explains the currents clearly better than
    ``stated``; None when ``stated`` fits or nothing fits clearly better.

    The slow samples are used when there are enough; else, with ``qdd`` given, an evenly spaced
    subset of all samples against the full nominal dynamics (:func:`gravity_fits`).
    """
    if stated not in KNOWN_ROBOTS:
        return None
    idx = slow_samples(qd)
    if idx.size >= MIN_SAMPLES:
        fits_list, what = gravity_fits(q[idx], current[idx]), "slow samples the nominal gravity"
    elif qdd is not None and qd.shape[0] >= MIN_SAMPLES:
        idx = np.linspace(0, qd.shape[0] - 1, min(MAX_SAMPLES, qd.shape[0])).astype(int)
        fits_list = gravity_fits(q[idx], current[idx], qd=qd[idx], qdd=qdd[idx])
        what = "samples the nominal dynamics (with a fitted friction)"
    else:
        return None
    fits = {fit.robot: fit for fit in fits_list}
    if not fits or not all(np.isfinite(fit.error) for fit in fits.values()):
        return None
    best = min(fits.values(), key=lambda fit: fit.error)
    own = fits[stated]
    if (best.robot == stated or own.error < STATED_FITS or best.error > CLEARLY_BETTER * own.error
            or best.error > OTHER_FITS):
        return None
    # the types about as good as the best (sizes of one family can be hard to tell apart)
    close = [fit.robot for fit in sorted(fits.values(), key=lambda fit: fit.error)
             if fit.error <= min(AS_GOOD * best.error, CLEARLY_BETTER * own.error)]
    names = " / ".join(close)
    return BetterFit(names, f"these currents fit {names}, not {stated}: at {idx.size} {what} of "
                     f"{best.robot} leaves {best.error:.0%} of the current unexplained, {stated}'s "
                     f"{own.error:.0%} (the bag does not record its robot)")


def robot_name(robot: RobotParams | str | Path) -> str:
    """The type name of a robot argument (its params, a name, or a params YAML's ``name``)."""
    if isinstance(robot, RobotParams):
        return robot.name
    text = str(robot)
    return text if text in KNOWN_ROBOTS else load_robot_params(robot).name
