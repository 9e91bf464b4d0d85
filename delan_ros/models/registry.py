"""The model zoo: every model of the paper's Table 1, one registry entry each.

Each :class:`ModelSpec` says which paper the model follows and what it assumes. All physics models
share the DeLaN core (H = L L^T, g = dV/dq, c from dH/dq; :mod:`delan_ros.models.lagrangian`) and
predict *motor currents* (the UR has no joint torque sensors): models without motor dynamics use the
nominal drive gain (params/*.yaml) as a fixed current-to-torque map. Ours, on top of the papers
(see docs/models.md): the nominal Pinocchio model is a structural prior, H = H_nom + L L^T,
g = g_nom + dV/dq, c = c_nom + c(L) (``ModelConfig.prior = "residual"``; kinematics / J likewise,
``kin_prior``); friction parameters (and the linear skip path of the black-box nets of delan-ffnn
and smm-c) start from a least-squares fit; the motor models add a
micro-motion stiction and a presliding (direction-memory) term, see :mod:`delan_ros.models.motor`.
"""

from __future__ import annotations

from dataclasses import dataclass

MODEL_VERSION = 1


@dataclass(frozen=True)
class ModelSpec:
    """Structure of one Table-1 model."""

    name: str
    follows: str  # the paper it follows
    assumes: str  # what it assumes
    rigid: bool = True  # DeLaN rigid-body core
    friction: str = "none"  # none | simple (viscous + Coulomb) | motor (Eq. 7-9 + presliding)
    learned_gain: bool = False  # r, k_t learnable (motor dynamics)
    external: str = "none"  # none | jf (direct Jacobian) | kf (kinematic differentiation)
    residual: bool = False  # black-box torque residual net(q, qd, qdd)
    dissipation: str = "none"  # none | matrix (D(q) qd, D PSD) | blackbox (net(q, qd))
    input_matrix: bool = False  # learned control-input matrix B(q): B(q) (k_t r i) = tau

    @property
    def uses_wrench(self) -> bool:
        return self.external != "none"


MODELS: dict[str, ModelSpec] = {spec.name: spec for spec in (
    ModelSpec("ffnn", "Lutter et al. 2019 (FFNN baseline)",
              "black box: i = net(cos q, sin q, qd, qdd); no physics, no external force",
              rigid=False),
    ModelSpec("delan", "Lutter et al. 2019 / Lutter & Peters 2023 (DeLaN with friction)",
              "rigid body + per-joint viscous and symmetric Coulomb friction; nominal drive gain; "
              "no external force", friction="simple"),
    ModelSpec("delan-ffnn", "Wu et al. 2024 (DeLaN + FFNN)",
              "rigid body + black-box residual torque net(q, qd, qdd) for all non-conservative "
              "effects (MLP + linear skip path on its inputs and tanh(qd / 0.01), the skip started "
              "from least squares: viscous, armature, Coulomb); nominal drive gain; no external "
              "force", residual=True),
    ModelSpec("lnn", "Liu et al. 2024 (Lagrangian model with dissipation and input matrix)",
              "rigid body + learned PSD damping matrix D(q, qd) qd + learned input matrix B(q) "
              "(tau = B(q) * gain * i); no explicit Coulomb term, no external force",
              dissipation="matrix", input_matrix=True),
    ModelSpec("smm-c", "Gupta et al. 2020 (structured mechanical model, control-affine)",
              "rigid body + black-box dissipative force net(q, qd) (MLP + linear skip path on its "
              "inputs and tanh(qd / 0.01), the skip started from least squares: viscous, Coulomb) "
              "+ control-affine input matrix B(q); no external force", dissipation="blackbox",
              input_matrix=True),
    ModelSpec("delan-motor", "Sun et al. 2025, section 3.1 (DeLaN-motor)",
              "rigid body + motor dynamics: learned r, k_t, asymmetric Coulomb (Eq. 8-9), viscous, "
              "learned tanh velocity scale, rotor armature (+ rotor inertia on the raw forward-difference "
              "acceleration, offline), current offset, presliding memory; no external force",
              friction="motor", learned_gain=True),
    ModelSpec("delan-jf", "Sun et al. 2025, section 3.2 (DeLaN-JF)",
              "delan + external torque J(q)^T F with a directly learned Jacobian (velocity loss)",
              friction="simple", external="jf"),
    ModelSpec("delan-kf", "Sun et al. 2025, section 3.2 (DeLaN-KF)",
              "delan + external torque J(q)^T F with J differentiated from learned kinematics "
              "(pose loss)", friction="simple", external="kf"),
    ModelSpec("delan-mjf", "Sun et al. 2025 (DeLaN-MJF, Fig. 2)",
              "delan-motor + directly learned Jacobian external force term",
              friction="motor", learned_gain=True, external="jf"),
    ModelSpec("delan-mkf", "Sun et al. 2025 (DeLaN-MKF, Fig. 2)",
              "delan-motor + kinematic-differentiation external force term",
              friction="motor", learned_gain=True, external="kf"),
)}


def get_spec(name: str) -> ModelSpec:
    """The spec of a Table-1 model name; ValueError names the known ones."""
    try:
        return MODELS[name]
    except KeyError:
        raise ValueError(f"unknown model '{name}' (known: {', '.join(MODELS)})") from None

