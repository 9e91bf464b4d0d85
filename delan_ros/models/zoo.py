"""One parametrised model class for the whole zoo; the computation is back-end generic.

:class:`ZooModel` (torch ``nn.Module``) owns the parameters; :meth:`ZooModel.terms` computes every
term for ``xp`` = torch (training) or numpy (inference, via :meth:`ZooModel.numpy_params`), so the
physics is written once.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np
import torch
from torch import nn

from delan_ros.models import jacobian as jac
from delan_ros.models import terms as term_registry
from delan_ros.models.heads import HEADS, Inputs, active_heads
from delan_ros.models.lagrangian import assemble_cholesky, n_cholesky, rigid_body
from delan_ros.models.networks import Array, Params, joint_features, mlp
from delan_ros.models.registry import ModelSpec, get_spec
from delan_ros.models.terms import active_terms
from delan_ros.models.terms.friction import held_states


@dataclass
class ModelConfig:
    """Hyper-parameters of a model (saved in the model file)."""

    hidden: tuple[int, ...] = (64, 64)  # DeLaN trunk (L and V heads)
    activation: str = "tanh"
    diag_shift: float = 0.01  # positive shift of L's diagonal [sqrt(kg m^2)]
    potential_scale: float = 100.0  # V = scale * net [J]
    kin_hidden: tuple[int, ...] = (64, 64)  # Jacobian / kinematics net
    blackbox_hidden: tuple[int, ...] = (128, 128)  # ffnn and residual / dissipation nets
    presliding_delta: float = 5e-4  # presliding length [rad] (motor models; model files keep theirs)
    presliding: bool = True  # motor models: use the presliding term
    presliding_play: float = 1.5e-4  # play (backlash) width on q before the presliding state [rad]:
    #                                  ignores the 1e-4 rad position flicker at standstill
    friction_velocity: float = 0.02  # initial tanh velocity scale eps / r [rad/s]
    stiction_velocity: float = 1e-4  # velocity scale of the micro-motion stiction term [rad/s]
    rotor_acceleration: bool = True  # motor models: rotor inertia I_r on the raw forward-difference
    #                                  acceleration (motor.rotor_torque; model files keep theirs)
    prior: str = "residual"  # residual: H, c, g = nominal (Pinocchio) + DeLaN; init: DeLaN fitted to
    #                          the nominal model first; none: DeLaN from scratch
    kin_prior: str = "residual"  # residual: kinematics / J = nominal (Pinocchio) + learned residual;
    #                              pretrain: learned head pre-trained on the kinematic loss; none
    inertial: bool = True  # motor models: learn the 10 inertial parameters of every link on top of
    #                        the nominal prior (models/terms/inertial.py; model files keep theirs)
    stribeck: bool = True  # motor models: Stribeck breakaway friction per joint (models/terms/friction.py)
    velocity_asymmetry: bool = True  # motor models: Coulomb level per direction of motion (same module)
    friction_hold: bool = True  # motor models: the Stribeck and direction-asymmetry levels follow the
    #                             presliding state, so they hold at standstill (models/terms/friction.py)
    friction_memory: bool = True  # motor models: Dahl friction with memory, c and x0 learned, a state
    #                               carried along the path (models/terms/friction_memory.py)
    blackbox_skip: str = "coulomb"  # delan-ffnn / smm-c black box = MLP(x) + W x_skip, W started from
    #                                 least squares: coulomb: x_skip = [x, tanh(qd / 0.01)]; linear:
    #                                 x_skip = x; none: MLP only (model files from before the skip)

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    @classmethod
    def from_dict(cls, raw: dict[str, Any]) -> "ModelConfig":
        known = {k: v for k, v in raw.items() if k in cls.__dataclass_fields__}
        for part in (*HEADS, *term_registry.TERMS) if raw else ():  # files from before a head / term
            for key, value in getattr(part, "old_files", {}).items():
                if key not in raw:
                    known[key] = value
        for key in ("hidden", "kin_hidden", "blackbox_hidden"):
            if key in known:
                known[key] = tuple(known[key])
        return cls(**known)


COULOMB_VELOCITY = 0.01  # velocity scale of the skip path's tanh(qd / v) column [rad/s] (as delan)


@dataclass
class Normalisation:
    """Scales of the data a model was trained on (per joint, SI units)."""

    qd_std: list[float] = field(default_factory=lambda: [1.0] * 6)
    qdd_std: list[float] = field(default_factory=lambda: [1.0] * 6)
    current_mean: list[float] = field(default_factory=lambda: [0.0] * 6)
    current_std: list[float] = field(default_factory=lambda: [1.0] * 6)

    @classmethod
    def from_data(cls, qd: np.ndarray, qdd: np.ndarray, current: np.ndarray) -> "Normalisation":
        std = lambda x: np.maximum(np.std(x, axis=0), 1e-3).tolist()  # noqa: E731
        return cls(std(qd), std(qdd), np.mean(current, axis=0).tolist(), std(current))


class ZooModel(nn.Module):
    """Any Table-1 model (see :mod:`delan_ros.models.registry`) for an n-joint arm."""

    def __init__(self, name: str, config: ModelConfig, *, gear_ratio: np.ndarray,
                 drive_gain: np.ndarray, max_torque: np.ndarray, norm: Normalisation,
                 seed: int = 0) -> None:
        super().__init__()
        self.spec: ModelSpec = get_spec(name)
        self.config, self.norm = config, norm
        spec, n = self.spec, len(drive_gain)
        self.n = n
        self.model_terms: list[Any] = []  # physical term components (models/terms), set below
        gen = torch.Generator().manual_seed(seed)
        f64 = lambda x: torch.as_tensor(np.asarray(x, dtype=np.float64))  # noqa: E731
        gear = np.asarray(gear_ratio, dtype=np.float64)
        gain = np.asarray(drive_gain, dtype=np.float64)
        self.register_buffer("eye", torch.eye(n, dtype=torch.float64))
        self.register_buffer("gear", f64(gear))
        self.register_buffer("gain0", f64(gain))
        self.register_buffer("qd_std", f64(norm.qd_std))
        self.register_buffer("qdd_std", f64(norm.qdd_std))
        self.register_buffer("i_mean", f64(norm.current_mean))
        self.register_buffer("i_std", f64(norm.current_std))
        self.register_buffer("tau_scale", f64(np.asarray(norm.current_std) * gain))
        self.gear_np, self.max_torque = gear, np.asarray(max_torque, dtype=np.float64)
        self.heads: list[Any] = active_heads(spec, config)  # structural parts (models/heads.py)
        for head in self.heads:
            head.register(self, gen)
        if not spec.rigid:
            return
        self.model_terms = active_terms(spec, config)
        for term in self.model_terms:
            term.register(self)

    # -- parameters --------------------------------------------------------------------------
    def torch_params(self) -> dict[str, torch.Tensor]:
        """Parameters and buffers by name (the ``P`` of :meth:`terms`)."""
        out: dict[str, torch.Tensor] = dict(self.named_buffers())
        out.update(dict(self.named_parameters()))
        return out

    def parameter_groups(self) -> tuple[list[nn.Parameter], list[nn.Parameter]]:
        """(network, physical) parameters: the heads' and terms' MLPs (``networks``) train at
        ``lr``, every other parameter at ``lr_physics``."""
        nets = {name for part in (*self.heads, *self.model_terms) for name in getattr(part, "networks", ())}
        network, physical = [], []
        for name, p in self.named_parameters():
            (network if name.split(".")[0] in nets else physical).append(p)
        return network, physical

    def numpy_params(self) -> dict[str, np.ndarray]:
        """Detached float64 numpy copies for autograd-free inference."""
        return {k: v.detach().cpu().numpy().astype(np.float64) for k, v in self.torch_params().items()}

    @property
    def uses_nominal(self) -> bool:
        """True when terms() needs nominal terms (``nominal`` argument, see :meth:`nominal_request`)."""
        return self.nominal_rigid or self.nominal_kinematics != "none"

    @property
    def nominal_rigid(self) -> bool:
        return self.spec.rigid and self.config.prior == "residual"

    @property
    def nominal_kinematics(self) -> str:
        """Nominal kinematics needed: "kf", "jf" or "none"."""
        if self.spec.external != "none" and self.config.kin_prior == "residual":
            return self.spec.external
        return "none"

    @property
    def blackbox_key(self) -> str | None:
        """Name of the black-box torque net with a linear skip path ("res", "dnet") or None."""
        if self.spec.residual:
            return "res"
        return "dnet" if self.spec.dissipation == "blackbox" else None

    def blackbox(self, xp: Any, P: Params, x: Array, qd: Array) -> Array:
        """Black-box torque (N, n) in units of ``tau_scale``: MLP(x) + W_lin x_skip.

        The skip path is a linear map of the net's own inputs x (normalised; "coulomb": plus
        tanh(qd / 0.01)); least squares starts it at viscous friction (+ armature for the residual
        net, + Coulomb). It is zero (absent) for files from before it (``blackbox_skip = "none"``).
        """
        key = self.blackbox_key
        y, _ = mlp(xp, P, key, getattr(self, key).n_layers, x, None, self.config.activation)
        if self.config.blackbox_skip == "none":
            return y
        if self.config.blackbox_skip == "coulomb":
            x = xp.concatenate([x, xp.tanh(qd / COULOMB_VELOCITY)], -1)
        return y + x @ P[f"{key}_lin"].swapaxes(0, 1)

    @property
    def uses_presliding(self) -> bool:
        return self.spec.friction == "motor" and self.config.presliding

    @property
    def uses_rotor_acceleration(self) -> bool:
        """True when terms() adds the rotor term for a given ``qdd_motor`` (motor models)."""
        return self.spec.friction == "motor" and self.config.rotor_acceleration

    def rotor_torque(self, xp: Any, P: Params, qdd: Array, qdd_motor: Array) -> Array | None:
        """The heads' rotor torque (N, n) on the raw motor acceleration [N m], None without a rotor term."""
        rotor = None
        for head in self.heads:
            part = head.rotor(self, xp, P, qdd, qdd_motor)
            if part is not None:
                rotor = part if rotor is None else rotor + part
        return rotor

    def drive_gain(self, xp: Any, P: Params) -> Array:
        """Current-to-torque gain r k_t (n,) [N m / A]."""
        if self.spec.learned_gain:
            return P["gain0"] * xp.exp(P["log_r"] + P["log_kt"])
        return P["gain0"]

    def kinematic_terms(self, xp: Any, P: Params, q: Array, *, jacobian: bool = True,
                        feat: tuple[Array, Array] | None = None,
                        nominal: dict[str, Array] | None = None) -> dict[str, Array]:
        """Learned kinematics: kf ``p`` (N, 3), ``R`` (N, 3, 3) [+ ``J_base`` (N, 6, n)]; jf ``J_local``.

        With the residual prior: p = p_nom + dp, R = R_nom R_d, J_v = J_v,nom + d(dp)/dq,
        J_w = J_w,nom + R_nom J_w,d (omega of R_nom R_d), J_local = J_local,nom + dJ.
        """
        act = self.config.activation
        residual = self.nominal_kinematics != "none"
        if residual and nominal is None:
            raise ValueError("this model adds the nominal kinematics: pass nominal=")
        x, dx = feat if feat is not None else joint_features(xp, q, P["eye"])
        if self.spec.external == "kf":
            ky, dky = mlp(xp, P, "knet", self.knet.n_layers, x, dx if jacobian else None, act)
            p = ky[:, :3]
            if not jacobian:
                R, _ = jac.rotation_6d(xp, ky[:, 3:9], ky[:, None, 3:9] * 0.0)
                J = None
            else:
                R, dR = jac.rotation_6d(xp, ky[:, 3:9], dky[:, :, 3:9])
                J = jac.kinematic_jacobian(xp, dky[:, :, :3], R, dR)
            if residual:
                Rn = nominal["R"]
                p, R = p + nominal["p"], Rn @ R
                if J is not None:
                    Jn = nominal["J_base"]
                    J = xp.concatenate([Jn[:, :3] + J[:, :3], Jn[:, 3:] + Rn @ J[:, 3:]], 1)
            out = {"p": p, "R": R}
            if J is not None:
                out["J_base"] = J
            return out
        if self.spec.external == "jf":
            jy, _ = mlp(xp, P, "jnet", self.jnet.n_layers, x, None, act)
            J_local = jy.reshape(-1, 6, self.n)
            if residual:
                J_local = J_local + nominal["J_local"]
            return {"J_local": J_local}
        return {}

    # -- the model -------------------------------------------------------------------------------
    def terms(self, xp: Any, P: Params, q: Array, qd: Array, qdd: Array,
              wrench: Array | None = None, z: Array | None = None,
              nominal: dict[str, Array] | None = None,
              qdd_motor: Array | None = None) -> dict[str, Array]:
        """Every term for a batch: current, tau parts, H, Hdot, c, g and the kinematic outputs.

        Args:
            q, qd, qdd: (N, n) [rad, rad/s, rad/s^2]; wrench: (N, 6) env on flange in tool0 or None.
            z: presliding state (N, n) for motor models (None: zero).
            nominal: nominal ``H``, ``Hdot``, ``c``, ``g`` (see
                :func:`delan_ros.models.inference.nominal_terms`), added to the learned DeLaN
                terms when the prior is ``residual``. Training adds the per-sample data of the
                model's terms (``inertial_Y``: their torque is added to ``tau_inertial``); without
                it the nominal terms must come from the prior with the terms folded in
                (:meth:`TrainedModel` does this, see :mod:`delan_ros.models.terms`).
            qdd_motor: raw forward-difference accelerations (N, n)
                (:func:`delan_ros.models.motor.motor_acceleration`) for the rotor term of motor
                models (in ``tau_inertial``); None: no rotor term.
        Returns:
            dict with ``current`` (N, n) [A], ``tau``, ``tau_inertial``, ``tau_coriolis``,
            ``tau_gravity``, ``tau_friction``, ``tau_external`` (N, n) [N m], ``H``, ``Hdot``
            (N, n, n), ``c``, ``g``; ``p``, ``R`` (learned kinematics, kf); ``J_local`` (jf).
        """
        spec, cfg, n = self.spec, self.config, self.n
        if not spec.rigid:
            return self.heads[0].predict(self, xp, P, q, qd, qdd)
        feat, dfeat = joint_features(xp, q, P["eye"])
        y, dy = mlp(xp, P, "lv", self.lv.n_layers, feat, dfeat, cfg.activation)
        m = n_cholesky(n)
        L, dL = assemble_cholesky(xp, y[:, :m], dy[:, :, :m], P["sd"], P["so"], cfg.diag_shift)
        g = cfg.potential_scale * dy[:, :, m]
        armatures = [a for a in (head.armature(xp, P) for head in self.heads) if a is not None]
        rb = rigid_body(xp, L, dL, g, qd, qdd, armatures[0] if armatures else None)
        H, Hdot, c, g, inertial = rb.H, rb.Hdot, rb.c, rb.g, rb.inertial
        if self.nominal_rigid:
            if nominal is None:
                raise ValueError("this model adds the nominal rigid-body terms: pass nominal=")
            H, Hdot = H + nominal["H"], Hdot + nominal["Hdot"]
            c, g = c + nominal["c"], g + nominal["g"]
            inertial = inertial + (nominal["H"] @ qdd[..., None])[..., 0]
        for term in self.model_terms:  # rigid-body terms: their torque in training, the prior's later
            extra = term.torque(xp, P, q, qd, qdd, nominal) if hasattr(term, "fold_prior") else None
            if extra is not None:
                inertial = inertial + extra
        tau_rb = inertial + c + g
        zero = qd * 0.0
        out: dict[str, Array] = {"H": H, "Hdot": Hdot, "c": c, "g": g, "tau_inertial": inertial,
                                 "tau_coriolis": c, "tau_gravity": g}
        x = Inputs(q, qd, qdd, feat, dfeat, tau_rb, z, nominal)
        friction = external = None
        for head in self.heads:  # friction laws, black boxes, dissipation: the non-rigid-body torque
            part = head.friction(self, xp, P, x)
            if part is not None:
                friction = part if friction is None else friction + part
        friction = zero if friction is None else friction
        held = held_states(cfg, nominal, z)  # + the presliding z for the terms that hold at rest
        for term in self.model_terms:  # additive terms: in the friction (non-rigid-body) torque
            if not hasattr(term, "fold_prior"):
                friction = friction + term.torque(xp, P, q, qd, qdd, held)
        for head in self.heads:  # external-force heads: learned kinematics and J^T F
            kin = head.external(self, xp, P, x, wrench)
            if kin is not None:
                out.update(kin[0])
                if kin[1] is not None:
                    external = kin[1] if external is None else external + kin[1]
        external = zero if external is None else external
        tau = tau_rb + friction + external
        rotor = None if qdd_motor is None else self.rotor_torque(xp, P, qdd, qdd_motor)
        if rotor is not None:
            out["tau_inertial"] = inertial + rotor
            tau = tau + rotor
        gain = self.drive_gain(xp, P)
        currents = [i for i in (head.current(self, xp, P, x, tau, gain) for head in self.heads)
                    if i is not None]
        current = currents[0] if currents else tau / gain
        out.update(current=current, tau=tau, tau_friction=friction, tau_external=external)
        return out
