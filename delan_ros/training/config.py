"""Training configuration (a typed dataclass saved in every model file)."""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from typing import Any

from delan_ros.models.zoo import ModelConfig


@dataclass
class TrainConfig:
    """Everything ``delan train`` needs besides the data; the defaults are the recommended ones."""

    model: str = "delan-motor"
    seed: int = 0
    epochs: int = 150  # maximum epochs; 0: the least-squares start only (no gradient phase)
    batch_size: int = 256
    lr: float = 1e-3  # networks
    lr_physics: float = 3e-3  # friction, motor and gain parameters (start from least squares)
    patience: int = 15  # early stopping: epochs without validation improvement
    val_fraction: float = 0.15  # of the training trajectories (split by trajectory)
    data_fraction: float = 1.0  # use this fraction of the training samples (paper's 10-100 % study)
    lam: float = 1.0  # weight of the kinematic loss (kf / jf models)
    prior_steps: int = 1500  # Adam steps fitting the DeLaN heads to the nominal model first
    friction_init: bool = True  # start friction / motor parameters from a least-squares fit
    friction_select: bool = True  # that start tries friction held at standstill or not and each Coulomb
    #                               velocity scale of trainer.COULOMB_SCALES, keeps the best on validation
    threads: int = 1  # torch CPU threads (1: fastest on a shared 2-core machine)
    max_minutes: float = 8.0  # cap of the main loop, in minutes of ``cap_clock``
    cap_clock: str = "wall"  # "wall": wall-clock time; "cpu": this process's CPU time (same epochs on a loaded machine)
    progress: bool = True  # tqdm progress bar
    model_config: ModelConfig = field(default_factory=ModelConfig)

    def to_dict(self) -> dict[str, Any]:
        out = asdict(self)
        out["model_config"] = self.model_config.to_dict()
        return out

    @classmethod
    def from_dict(cls, raw: dict[str, Any]) -> "TrainConfig":
        known = {k: v for k, v in raw.items() if k in cls.__dataclass_fields__}
        known["model_config"] = ModelConfig.from_dict(raw.get("model_config", {}))
        return cls(**known)

    def __post_init__(self) -> None:
        self.validate()

    def validate(self) -> None:
        """Raise ValueError on an unusable setting."""
        if not 0 < self.data_fraction <= 1:
            raise ValueError(f"data fraction must be in (0, 1], got {self.data_fraction}")
        if not 0 < self.val_fraction < 1:
            raise ValueError(f"validation fraction must be in (0, 1), got {self.val_fraction}")
        for key in ("batch_size", "threads"):
            if getattr(self, key) < 1:
                raise ValueError(f"{key} must be >= 1, got {getattr(self, key)}")
        if self.epochs < 0:
            raise ValueError(f"epochs must be >= 0, got {self.epochs}")
        if self.epochs == 0 and not self.friction_init:
            raise ValueError("epochs 0 keeps the least-squares start, which friction_init turns off")
        if self.lam < 0:
            raise ValueError(f"lambda must be >= 0, got {self.lam}")
        if self.cap_clock not in ("wall", "cpu"):
            raise ValueError(f"cap_clock must be 'wall' or 'cpu', got {self.cap_clock!r}")
