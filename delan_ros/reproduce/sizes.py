"""How big each experiment is: ``full`` / ``headline`` (the paper's sizes), ``quick``, ``medium``, ``ci``."""

from __future__ import annotations

from dataclasses import asdict, dataclass, field, replace
from typing import Any


@dataclass(frozen=True)
class Sizes:
    """Sizes of one ``delan reproduce`` run (every field goes into the cells' cache keys).

    Attributes:
        name: quick, full or ci.
        trajectories / test_trajectories: simulated recordings for training / testing per dataset.
        duration: seconds per trajectory (paper: 8 s).
        ur5_hz / ur10e_hz: output rates of the simulated UR5 (paper 50 Hz) and UR10e (paper 500 Hz).
        transport_hz: rate of the material-transport data (paper: downsampled to 50 Hz).
        transport_trajectories: its training recordings (None: ``trajectories``).
        epochs, batch_size, patience, max_minutes: training limits; hidden: network widths of every model.
        seeds: repeats of the training cells; fig9_repeats: repeats per data fraction.
        lambdas, magnitudes_n, factors, fractions: the grids of Figs 5, 6, 8 and 9.
        real_resample_hz, real_max_files: the real UR10e split (None: every file, native rate).
        tracking_s: closed-loop seconds (Table 5); inference_seconds: timing per measurement.
        models: per experiment key, the models it runs (a key not listed: every model of the experiment).
        scenarios: the Table 3 scenarios of Fig 7 (None: all seven).
        experiments: the experiment keys a run of these sizes makes when ``--only`` is not given (None: all).
    """

    name: str
    trajectories: int
    test_trajectories: int
    duration: float
    ur5_hz: float = 50.0
    ur10e_hz: float = 500.0
    transport_hz: float = 50.0
    transport_trajectories: int | None = None
    epochs: int = 150
    batch_size: int = 256
    patience: int = 15
    max_minutes: float = 8.0
    cap_clock: str = "wall"  # how max_minutes is measured: "wall" or "cpu" (process CPU time)
    hidden: int = 64
    seeds: int = 1
    fig9_repeats: int = 10
    lambdas: tuple[float, ...] = (1e-3, 1e-2, 1e-1, 1.0, 10.0, 100.0, 1e3)
    magnitudes_n: tuple[float, ...] = (0.0, 2.0, 5.0, 8.0, 10.0, 20.0, 30.0, 50.0)
    factors: tuple[float, ...] = (1.0, 2.0, 5.0, 10.0, 20.0)
    fractions: tuple[float, ...] = (0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 1.0)
    real_resample_hz: float | None = None
    real_max_files: int | None = None
    tracking_s: float = 8.0
    inference_seconds: float = 0.5
    models: dict[str, tuple[str, ...]] = field(default_factory=dict)
    scenarios: tuple[str, ...] | None = None
    experiments: tuple[str, ...] | None = None
    extra: dict[str, Any] = field(default_factory=dict)

    def runs(self, key: str, model: str) -> bool:
        """Whether experiment ``key`` runs ``model`` at these sizes."""
        return key not in self.models or model in self.models[key]

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


HEADLINE_MINUTES = 2.0  # CPU-time cap per headline cell, so that its 94 cells fit 3 h on 2 idle cores
FULL = Sizes("full", trajectories=200, test_trajectories=40, duration=8.0, seeds=3)
# fewer grid points, not too little data: 240 moves of 4 s at 12.5 Hz per training set (10k samples). A
# network trained from scratch (the paper variant) learns from the number of distinct moves it sees, not
# from more samples of the same few: 40 x 6 s at 50 Hz (the same 10k samples) left them at R2 0.4-0.5
# (docs/reproduce.md, "Why the paper-style models did not learn"); the transport task (noise, the FK net of
# delan-mkf / mjf from scratch) gets four times the moves (at 480 paper-style delan-mkf overfits its
# pose loss: R2 0.771; at 960 0.821, docs/reproduce.md); every real train file at 50 Hz
QUICK_UR5 = ("ffnn", "delan", "delan-kf")
QUICK = Sizes("quick", trajectories=240, test_trajectories=20, duration=4.0, ur5_hz=12.5, ur10e_hz=12.5,
              transport_hz=12.5, transport_trajectories=960, epochs=30, batch_size=128, patience=8,
              max_minutes=2.0, cap_clock="cpu", hidden=64, fig9_repeats=1, lambdas=(0.1, 10.0),
              magnitudes_n=(10.0, 50.0), fractions=(0.3, 1.0),
              real_resample_hz=50.0, real_max_files=None, tracking_s=4.0, inference_seconds=0.2,
              scenarios=("random_disturbance", "vibration"),
              models={"fig6": ("delan", "delan-kf"), "fig7": QUICK_UR5, "fig8": QUICK_UR5,
                      "table4": ("ffnn", "delan-mjf", "delan-mkf"), "fig9": ("ffnn", "delan-mkf"),
                      "table5": ("delan", "delan-kf")})
# the largest this 2-core VM allows for a few experiments in about an hour (docs/reproduce.md)
MEDIUM = Sizes("medium", trajectories=30, test_trajectories=8, duration=6.0, ur10e_hz=50.0, epochs=40,
               batch_size=128, patience=8, max_minutes=2.0, hidden=64, fig9_repeats=3,
               lambdas=(1e-3, 1e-1, 1.0, 10.0, 1e3), magnitudes_n=(0.0, 10.0, 30.0, 50.0),
               fractions=(0.1, 0.3, 1.0), tracking_s=6.0)
CI = Sizes("ci", trajectories=6, test_trajectories=2, duration=3.0, ur10e_hz=50.0, epochs=8,
           batch_size=64, patience=3, max_minutes=0.2, hidden=16, fig9_repeats=1, lambdas=(1e-2, 1.0),
           magnitudes_n=(0.0, 20.0), factors=(1.0, 20.0), fractions=(0.3, 1.0),
           real_resample_hz=25.0, real_max_files=3, tracking_s=1.0, inference_seconds=0.05,
           models={"fig8": ("ffnn", "delan", "delan-kf", "delan-mkf")})
# the cells that carry the paper's claims (Table 2, Fig 7's seven scenarios for six models, Fig 8 at 1x
# and 20x, Table 4) at the paper's data sizes and training budget; about 3 h on 2 cores (docs/reproduce.md)
HEADLINE_MODELS = ("ffnn", "delan", "delan-kf", "delan-jf", "delan-mkf", "delan-mjf")
HEADLINE = replace(FULL, name="headline", seeds=1, factors=(1.0, 20.0), max_minutes=HEADLINE_MINUTES, cap_clock="cpu",
                   models={"fig7": HEADLINE_MODELS, "fig8": HEADLINE_MODELS},
                   experiments=("table2", "fig7", "fig8", "table4"))
SIZES = {s.name: s for s in (QUICK, MEDIUM, FULL, HEADLINE, CI)}
