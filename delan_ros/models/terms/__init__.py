"""Physical model terms as components: each term owns its parameters, its least-squares start,
its torque in training and its inference path (docs/extending.md, "Adding a model term").

A term is an object with

* ``name`` and ``applies(spec, config) -> bool``: whether a zoo model carries it (decided from the
  registry spec and the :class:`~delan_ros.models.zoo.ModelConfig`, so model files keep theirs);
* ``register(net)``: add its parameters / buffers to the :class:`~delan_ros.models.zoo.ZooModel`
  (physical parameters, trained at ``lr_physics``; MLPs named in an optional ``networks`` at ``lr``);
  ``old_files``: the config values model files saved before the term stand for (its flag: False);
* ``training_tensors(net, robot, q, qd, qdd) -> dict``: per-sample data it needs in training, stored
  as ``nom_<key>`` and handed to ``torque`` in its ``nominal`` argument ({} if none);
* ``torque(xp, P, q, qd, qdd, nominal) -> (N, n)``: its joint torque [N m] for numpy or torch;
* ``least_squares(net, robot, q, qd, qdd) -> (N, n, k)`` or None: columns of its k parameters that
  join the least-squares start of the friction / motor parameters, optionally
  ``least_squares_bounds(net) -> (lower, upper)`` (default: free), and ``set_least_squares(net, x)``
  to store the fit (returns a dict for the training log);

and one of two inference paths:

* a **rigid-body term** has ``fold_prior(robot_model, P) -> RobotModel``: the nominal prior with the
  term folded in (e.g. corrected link inertias). In training its ``torque`` (with the regressor in
  ``nominal``) is added to the rigid-body torque; at inference ``torque`` gets no regressor and
  returns None, and the prior carries it, so H, c, g, the reference path and the fused path
  (``models/fast.py``) include it exactly with no extra code;
* an **additive term** has no ``fold_prior``: its ``torque`` is added to ``tau_friction`` in
  training, in the reference path and in the fused path's friction sum
  (``FastPredictor.additive_terms``); an optional ``cache(P)`` adds its parameter-only factors to
  the inference parameters once.

A **stateful** additive term (``stateful = True``, e.g. friction with memory) also has
``sequence_data(net, q, trajectory)`` / ``sequence_state(P, data)`` (its state along the ordered
training set, torch, recomputed every optimiser step so the gradient reaches its parameters) and
``state(P, q_played, q_prev, z_prev)`` (numpy, streaming); its ``torque`` reads the state from
``nominal[STATE_KEY]``. :class:`~delan_ros.models.trained.TrainedModel` carries the state between
calls and resets it in ``reset_state()``.

:data:`TERMS` is the registry; :func:`active_terms` picks a model's terms in registry order.
"""

from __future__ import annotations

from typing import Any

from delan_ros.models.terms.friction import StribeckTerm, VelocityAsymmetryTerm
from delan_ros.models.terms.friction_memory import FrictionMemoryTerm
from delan_ros.models.terms.inertial import InertialTerm

TERMS: list[Any] = [InertialTerm(), StribeckTerm(), VelocityAsymmetryTerm(), FrictionMemoryTerm()]


def active_terms(spec: Any, config: Any) -> list[Any]:
    """The registered terms a model with this spec and config carries."""
    return [term for term in TERMS if term.applies(spec, config)]
