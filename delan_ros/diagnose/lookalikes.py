"""Look-alike effects: which candidates resemble each other, which one is the simpler, and the notes
that say when the data cannot tell two of them apart (each component declares its own: its
``lookalikes``, ``simpler``, ``plainer``, ``tell_apart`` and ``pair``)."""

from __future__ import annotations

from delan_ros.diagnose.results import Finding
from delan_ros.sim.catalogue import Catalogue

TELL_APART = "record a richer excitation (faster and slower motion, standstills, other poses)"
#: Look-alikes whose held-out block losses differ by less than this paired t are indistinguishable.
Z_SAME = 2.0


def lookalikes(catalogue: Catalogue, name: str) -> tuple[str, ...]:
    """Look-alikes of a candidate (an effect or a declared pair ``a+b``) in ``catalogue``.

    Raises:
        ValueError: ``name`` is not a registered effect (no silent "no alternatives").
    """
    return catalogue.lookalikes(name)


def pair_members(catalogue: Catalogue) -> set[str]:
    """The effects that are part of a declared pair candidate."""
    return {part for pair in catalogue.pairs() for part in pair.split("+")}


def pairs_with(catalogue: Catalogue, name: str) -> list[str]:
    """The declared pair candidates ``name`` is a member of."""
    return [pair for pair in catalogue.pairs() if name in pair.split("+")]


def _simpler(catalogue: Catalogue, name: str) -> str | None:
    return catalogue.component(name).simpler if name in catalogue else None


def lookalike_notes(catalogue: Catalogue, findings: list[Finding]) -> list[str]:
    """One note per finding whose valid look-alike explains the data as well (|z| < Z_SAME)."""
    notes, found, seen = [], {f.effect for f in findings}, set()
    for f in findings:
        if id(f.alternatives) in seen:  # the second member of a pair found together
            continue
        seen.add(id(f.alternatives))
        label = " + ".join(g.effect for g in findings if g.alternatives is f.alternatives)
        for alt in f.alternatives:
            name = alt["effect"]
            if not alt.get("valid") or abs(alt["z"]) >= Z_SAME or name in found or "+" in name:
                continue
            hint = catalogue.hint(f.effect, name) or TELL_APART
            notes.append(f"{label} or {name}: indistinguishable on this motion (held-out "
                         f"z = {alt['z']:.1f}); {label} reported as the simpler or better one; "
                         f"{hint}")
    return notes


def plainer(catalogue: Catalogue, simple: str, rich: str) -> bool:
    """Whether look-alike ``simple`` has fewer parameters than ``rich`` and is preferred to it."""
    return "+" not in rich and simple in catalogue.component(rich).plainer


def nested_in(catalogue: Catalogue, simple: str, rich: str) -> bool:
    """Whether candidate ``simple`` is a special case of candidate ``rich``."""
    parts = rich.split("+")
    return (_simpler(catalogue, rich) == simple or (len(parts) > 1 and simple in parts)
            or any(_simpler(catalogue, p) == simple for p in parts))
