"""Inference API shared by every dynamics model: the types, the nominal model, loading a model file.

A facade: :class:`Prediction`, :class:`DynamicsModel` and :func:`as_batch` live in
:mod:`delan_ros.models.prediction` (the leaf, with the sign conventions), :func:`nominal_terms` and
:class:`NominalModel` in :mod:`delan_ros.models.nominal`, model files in
:mod:`delan_ros.models.modelfile`. Modules inside ``models/`` import those, never this one.
"""

from __future__ import annotations

from pathlib import Path

from delan_ros.models.nominal import NominalModel, nominal_terms
from delan_ros.models.prediction import DynamicsModel, Prediction, as_batch
from delan_ros.robot.params import RobotParams

__all__ = ["DynamicsModel", "NominalModel", "Prediction", "as_batch", "load_model", "nominal_terms"]


def load_model(path: str | Path, robot: RobotParams | str | None = None) -> DynamicsModel:
    """Load a trained model file (``delan train``) or an overlay as a :class:`DynamicsModel`.

    Args:
        path: model file (.pt) written by ``delan train``, or a ``delan diagnose --write-overlay``
            YAML file (nominal + identified effects: :mod:`delan_ros.models.overlay_model`).
        robot: expected robot (its params, resolved once at the edge, or its name); a model
            trained for another robot is a ValueError.
    Returns:
        A model with ``predict`` running without autograd.
    """
    from delan_ros.models.modelfile import load_checkpoint_model  # torch only when loading
    from delan_ros.models.overlay_model import is_overlay_path, load_overlay_model

    if is_overlay_path(path):
        return load_overlay_model(path, robot)

    return load_checkpoint_model(Path(path), robot=robot)
