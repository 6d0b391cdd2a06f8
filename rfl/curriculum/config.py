"""Typed schema of the ``curriculum`` config group (values in ``conf/curriculum/*.yaml``).

One schema serves both options; each field says which option reads it. The start, step and
evaluation level of the difficulty are not here: they come from the ``uncertainty`` group
(paper Table I: ``uncertainty.initial``, ``uncertainty.increment``, ``uncertainty.eval``).
"""

from __future__ import annotations

from dataclasses import dataclass, field

from hydra.core.config_store import ConfigStore

DEFAULT_WINDOW_EPISODES = 10
"""Finished episodes of one environment per curriculum decision (the paper gives no value for
its simulations; its hardware run used 15). With 10, every window success rate is a multiple of
0.1, so the thresholds 0.6 and 0.7 are reachable values and the hold band is 6 or 7 successes."""

DEFAULT_LOWER = 0.6
"""Paper §V-C: a window success rate below this decreases the difficulty."""

DEFAULT_UPPER = 0.7
"""Paper §V-C: a window success rate above this increases the difficulty."""


@dataclass
class CurriculumConfig:
    """The ``curriculum`` group.

    Attributes:
        name: ``"adaptive"`` (paper §V-C) or ``"fixed"`` (the paper's "without curriculum").
        window: finished episodes per decision, per environment (adaptive; fixed uses it only
            to group its ``history`` records).
        lower: adaptive: window success rate below this -> one increment easier, in [0, 1].
        upper: adaptive: window success rate above this -> one increment harder, in [0, 1].
        adapt: adaptive: the axes that adapt, a subset of ``["pos", "ori"]``; an axis not
            listed stays at ``uncertainty.initial``.
        max_pos: adaptive: cap on the position std in m; ``None`` = unbounded.
        max_ori: adaptive: cap on the tilt std in rad; ``None`` = unbounded.
        level: fixed: which row of the uncertainty group the difficulty stays at,
            ``"eval"`` (the paper's baseline) or ``"initial"``.
    """

    name: str = "adaptive"
    window: int = DEFAULT_WINDOW_EPISODES
    lower: float = DEFAULT_LOWER
    upper: float = DEFAULT_UPPER
    adapt: list[str] = field(default_factory=lambda: ["pos", "ori"])
    max_pos: float | None = None
    max_ori: float | None = None
    level: str = "eval"


def register(cs: ConfigStore) -> None:
    """Store :class:`CurriculumConfig` in ``cs`` as ``curriculum/curriculum_schema``."""
    cs.store(group="curriculum", name="curriculum_schema", node=CurriculumConfig)
