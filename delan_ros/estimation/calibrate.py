"""``delan calibrate``: fit the contact-free residual spread of a model (uncertainty.py) on
contact-free recordings and store it in the model file (.pt) or overlay (.yaml), so the estimator
sets its collision thresholds from one target false-alarm rate. Re-runnable on any model file
(a retrained bundled model: run it again); ``delan train`` runs it on its training data."""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

from delan_ros.estimation.contact_test import ContactTest
from delan_ros.robot.params import RobotParams
from delan_ros.estimation.uncertainty import (
    REGIMES,
    STATISTICS,
    ContactState,
    SpreadModel,
    StateSettings,
    fit_spread,
    fit_tail,
    statistic,
)


def _run(model: Any, config: Any, rec: Any, test: ContactTest) -> list[tuple]:
    from delan_ros.estimation.core import EstimatorCore

    reset = getattr(model, "reset_state", None)
    if callable(reset):  # a model with state (presliding): every recording starts fresh
        reset()
    meta = getattr(model, "meta", None)
    if isinstance(meta, dict) and "residual_spread" in meta:  # a spread calibrated before: not used
        model.meta = {k: v for k, v in meta.items() if k != "residual_spread"}
    try:
        core = EstimatorCore(model, replace(config, collision_without_model=True))
    finally:
        if isinstance(meta, dict):
            model.meta = meta
    test.use_jacobian(core.wrench.jacobian)
    core.contact = test
    core.detector = test.detector
    core.process_batch(rec.stamps, rec.q, rec.qd, rec.current)
    return test.records or []


def fit_model_spread(model: Any, recordings: Sequence[Any], config: Any = None,
                     source: str = "", settings: StateSettings | None = None) -> SpreadModel:
    """Spread of ``model``'s residual on contact-free ``recordings`` (Recording objects with
    stamps, q, qd, current): features and |r - b| per sample, NNLS fit, then the tails of both
    test statistics on the same data."""
    from delan_ros.estimation.core import EstimatorConfig

    config = config or EstimatorConfig()
    feats, devs = [], []
    for rec in recordings:
        test = ContactTest(None, 1.0)
        test.state = ContactState(None, settings, keep_features=True)
        rows = _run(model, config, rec, test)
        feats.append(np.array([r[1] for r in rows]))
        devs.append(np.array([r[2] for r in rows]))
    spread = fit_spread(np.concatenate(feats), np.concatenate(devs), settings, source=source)
    per_run = []
    for rec in recordings:
        spread.tail = {f"{k}_{x}": {"u": 1e9, "beta": 1.0, "rate_u": 1.0}
                       for k in STATISTICS for x in REGIMES}
        rows = _run(model, config, rec, ContactTest(spread, 1.0, record=True))
        t = np.array([r[0] for r in rows]) * 1e-9
        dev, sig = np.array([r[2] for r in rows]), np.array([r[3] for r in rows])
        values = {k: statistic(dev, sig, k) for k in STATISTICS if k != "force"}
        values["force"] = np.array([r[4] for r in rows])
        per_run.append((t, values, np.array([r[5] for r in rows])))
    tail = {}
    for k in STATISTICS:  # each regime its own tail (the others' samples count as 0)
        for i, name in enumerate(REGIMES):
            tail[f"{k}_{name}"] = fit_tail((t, np.where(g == i, v[k], 0.0)) for t, v, g in per_run)
    spread.tail = tail
    return spread


def write_spread(model_path: str | Path, spread: SpreadModel, out: str | Path | None = None) -> Path:
    """Store the spread in a model file (.pt: key ``residual_spread``) or an overlay (.yaml: a
    ``residual_spread:`` section); atomic replace; returns the written path."""
    from delan_ros.data.outputs import staged, write_text_atomic

    src, dst = Path(model_path), Path(out or model_path)
    if src.suffix in (".yaml", ".yml"):
        import yaml

        raw = yaml.safe_load(src.read_text()) or {}
        raw["residual_spread"] = spread.to_dict()
        write_text_atomic(dst, yaml.safe_dump(raw, sort_keys=False))
    else:
        import torch

        from delan_ros.models.modelfile import read_checkpoint

        raw = read_checkpoint(src)
        raw["residual_spread"] = spread.to_dict()
        with staged(dst) as tmp:
            torch.save(raw, tmp)
    return dst


def calibrate(model_path: str | Path, bags: Iterable[str | Path], robot: RobotParams | str | None = None,
              out: str | Path | None = None, config: Any = None,
              settings: StateSettings | None = None, topics: dict[str, str] | None = None
              ) -> tuple[Path, SpreadModel]:
    """Load the model, read the contact-free bags / CSV logs (``topics``: remapped input topics),
    fit, store. Returns (path, spread)."""
    from delan_ros.estimation.core import make_model

    model = make_model(str(model_path), robot)
    bags = list(bags)
    recordings = [_read(b, model.robot, topics) for b in bags]
    spread = fit_model_spread(model, recordings, config,
                              source=", ".join(Path(b).name for b in bags), settings=settings)
    return write_spread(model_path, spread, out), spread


def _read(path: str | Path, robot: str, topics: dict[str, str] | None = None) -> Any:
    path = Path(path)
    if path.suffix == ".csv":
        from delan_ros.data.importers import import_csv

        return import_csv(path, robot)[0]
    from delan_ros.data.bags import read_bag

    return read_bag(path, robot=robot, topics=topics, extras=False, kinematics=False)


def calibrate_after_training(out: Path, bags: Sequence[str | Path], robot: RobotParams | str,
                             topics: dict[str, str] | None, external_forces: bool) -> str:
    """`delan train`'s last step: :func:`calibrate` on the training data (contact-free by
    assumption; not when it has F/T forces in it); the line the command prints, a failure included."""
    if external_forces:
        return (f"residual spread not calibrated: the training data has external forces (the "
                f"F/T topic); run `delan calibrate {out} BAGS` on contact-free recordings")
    try:
        _, spread = calibrate(out, bags, robot=robot, topics=topics)
    except (ValueError, RuntimeError, FloatingPointError) as error:
        return f"WARNING: residual spread not calibrated ({error}); run `delan calibrate {out} BAGS`"
    return f"residual spread calibrated on the training data; {thresholds_text(spread)}"


def thresholds_text(spread: SpreadModel) -> str:
    """The z thresholds of each regime at the estimator's default ``false_alarms_per_hour`` and
    the sigma floor: the line `delan calibrate` and `delan train` print."""
    from delan_ros.estimation.core import EstimatorConfig

    rate, kind = EstimatorConfig.false_alarms_per_hour, EstimatorConfig.contact_statistic
    levels = ", ".join(f"{regime} {spread.z_threshold(rate, kind, regime):.1f}"
                       for regime in REGIMES)
    floor = "" if spread.floor is None else " ".join(f"{float(x):.2f}" for x in spread.floor)
    return (f"{kind} statistic thresholds at {rate:g} false alarms/h: {levels}; "
            f"sigma floor [N m] {floor}")
