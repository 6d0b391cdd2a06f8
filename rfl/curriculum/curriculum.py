"""Adaptive domain randomisation over the hole's pose uncertainty (paper §V-C, Table I).

The difficulty is the pair ``(pos_std, ori_std)``: the std of the hole's horizontal position
in m and of its tilt in rad (see :mod:`rfl.sim.uncertainty`). Every training environment owns
one curriculum and adapts on its own (the paper's change to the curriculum it builds on).

Rule of :class:`AdaptiveCurriculum`, per environment:

- Episodes are grouped into consecutive, non-overlapping windows of ``window`` finished
  episodes. Non-overlapping, so every decision is made from episodes played at one single
  difficulty, and a new difficulty is judged only by episodes played at it.
- At the end of a window, with ``rate = successes / window``: ``rate < lower`` -> one
  increment easier; ``rate > upper`` -> one increment harder; otherwise (the boundary values
  ``lower`` and ``upper`` included, as the paper's "below 0.6" / "above 0.7" read) unchanged.
- Each adapted axis moves by its own increment and is clamped to ``[0, max]`` (``max=None``:
  no upper bound). Axes not in ``adapt`` stay at their initial value.

The stds live on the grid ``initial + k * increment`` (``k`` an integer step count, so no
floating-point drift), clamped to ``[0, max]``. A step towards a bound that is already reached
is not taken, so one step back always leaves the bound: e.g. initial 5 mm, increment 2 mm
gives 5, 3, 1, 0 (clamped), and one step up from there gives 1 mm again.

:class:`FixedCurriculum` keeps one difficulty (the paper's "joint space hybrid (without
curriculum)" baseline trains at the uncertainty group's ``eval`` values); it still records
one history row per window, so both options give the same training-history table.

No randomness and no global state: the outcome sequence alone determines the difficulty.
"""

from __future__ import annotations

import copy
import math
from abc import ABC, abstractmethod
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass
from typing import Any

from rfl.curriculum.config import DEFAULT_LOWER, DEFAULT_UPPER, DEFAULT_WINDOW_EPISODES
from rfl.errors import ConfigError

AXES: tuple[str, str] = ("pos", "ori")
"""The difficulty's axes, in the order of :meth:`Curriculum.current`."""

HISTORY_COLUMNS: tuple[str, ...] = (
    "env_id",
    "episode",
    "success_rate",
    "pos_std",
    "ori_std",
    "change",
)
"""Columns of :meth:`Curriculum.history_rows`, in order; also those of a run's ``curriculum.csv``
(:data:`rfl.analysis.schema.CURRICULUM_COLUMNS`)."""

_DECIMALS = 12
"""Stds are rounded to 1e-12 (m or rad) so that grid values print as typed (0.009, not
0.009000000000000001); far below any physical meaning."""


@dataclass(frozen=True)
class WindowRecord:
    """What happened at the end of one window of one environment.

    Attributes:
        env_id: the environment.
        episode: episodes this environment had finished at the end of the window.
        success_rate: successes / window over the window, in [0, 1].
        pos_std: position std after the update, m.
        ori_std: tilt std after the update, rad.
        change: the rule's decision: -1 easier, 0 hold, +1 harder (a step blocked by a
            bound is still recorded as requested; ``pos_std``/``ori_std`` show the result).
    """

    env_id: int
    episode: int
    success_rate: float
    pos_std: float
    ori_std: float
    change: int


class Curriculum(ABC):
    """Per-environment difficulty state: ``update`` after each episode, ``current`` at reset.

    Attributes:
        env_id: the environment this instance belongs to.
        history: one :class:`WindowRecord` per finished window, oldest first.
    """

    env_id: int
    history: list[WindowRecord]

    @abstractmethod
    def update(self, success: bool) -> None:
        """Record one finished episode of this environment and adapt at a window's end."""

    @abstractmethod
    def current(self) -> tuple[float, float]:
        """The difficulty for the next episode: ``(pos_std in m, ori_std in rad)``."""

    @abstractmethod
    def state_dict(self) -> dict[str, Any]:
        """Everything needed to resume exactly, as plain Python values (JSON/torch-savable)."""

    @abstractmethod
    def load_state_dict(self, d: dict[str, Any]) -> None:
        """Restore :meth:`state_dict` output; afterwards the behaviour is identical."""

    def history_rows(self) -> list[dict[str, Any]]:
        """:attr:`history` as rows for ``pandas.DataFrame`` / CSV (:data:`HISTORY_COLUMNS`)."""
        return [asdict(r) for r in self.history]


def _check_std(value: Any, key: str) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise ConfigError(key, f"must be a finite number, got {value!r}")
    if value < 0:
        raise ConfigError(key, f"a standard deviation must be >= 0, got {value!r}")
    return float(value)


def _check_window(window: Any) -> int:
    if isinstance(window, bool) or not isinstance(window, int) or window < 1:
        raise ConfigError("curriculum.window", f"must be an integer >= 1, got {window!r}")
    return window


def _check_env_id(env_id: Any) -> int:
    if isinstance(env_id, bool) or not isinstance(env_id, int) or env_id < 0:
        raise ValueError(f"env_id must be an integer >= 0, got {env_id!r}")
    return env_id


class _WindowedCurriculum(Curriculum):
    """Shared bookkeeping: episode count, the open window, and the history."""

    _kind: str = ""

    def __init__(self, env_id: int, window: int) -> None:
        self.env_id = _check_env_id(env_id)
        self.window = _check_window(window)
        self.episodes = 0
        """Episodes this environment has finished."""
        self._window_successes = 0
        self._window_episodes = 0
        self.history = []

    def update(self, success: bool) -> None:
        self.episodes += 1
        self._window_episodes += 1
        self._window_successes += int(bool(success))
        if self._window_episodes < self.window:
            return
        rate = self._window_successes / self.window
        change = self._decide(rate)
        self._apply(change)
        pos, ori = self.current()
        self.history.append(WindowRecord(self.env_id, self.episodes, rate, pos, ori, change))
        self._window_successes = 0
        self._window_episodes = 0

    @abstractmethod
    def _decide(self, rate: float) -> int:
        """-1, 0 or +1 for a window success rate ``rate``."""

    @abstractmethod
    def _apply(self, change: int) -> None:
        """Move the difficulty one step in direction ``change`` (0: no move)."""

    @abstractmethod
    def _settings(self) -> dict[str, Any]:
        """The constructor arguments, checked against a loaded state."""

    @abstractmethod
    def _get_levels(self) -> list[int]: ...

    @abstractmethod
    def _set_levels(self, levels: list[int]) -> None: ...

    def state_dict(self) -> dict[str, Any]:
        return {
            "kind": self._kind,
            "env_id": self.env_id,
            "settings": self._settings(),
            "episodes": self.episodes,
            "window_episodes": self._window_episodes,
            "window_successes": self._window_successes,
            "levels": self._get_levels(),
            "history": self.history_rows(),
        }

    def load_state_dict(self, d: dict[str, Any]) -> None:
        """Restore a state saved by an instance built with the same settings.

        Raises:
            ValueError: ``d`` is for another kind of curriculum or another env_id.
            ConfigError: ``d`` was saved under different settings (names the config key).
        """
        if d.get("kind") != self._kind:
            raise ValueError(
                f"state_dict is for a {d.get('kind')!r} curriculum, not {self._kind!r}"
            )
        if d.get("env_id") != self.env_id:
            raise ValueError(f"state_dict is for env_id {d.get('env_id')}, not {self.env_id}")
        mine, saved = self._settings(), d["settings"]
        for key in mine:
            if saved.get(key) != mine[key]:
                raise ConfigError(
                    key,
                    f"the checkpoint was saved with {saved.get(key)!r}, config has {mine[key]!r}",
                )
        episodes, w_eps, w_succ = d["episodes"], d["window_episodes"], d["window_successes"]
        if not (0 <= w_succ <= w_eps < self.window and w_eps <= episodes):
            raise ValueError(f"inconsistent window counts in state_dict: {w_eps=}, {w_succ=}")
        self.episodes = int(episodes)
        self._window_episodes = int(w_eps)
        self._window_successes = int(w_succ)
        self._set_levels([int(k) for k in d["levels"]])
        self.history = [WindowRecord(**row) for row in copy.deepcopy(d["history"])]


class AdaptiveCurriculum(_WindowedCurriculum):
    """Paper §V-C: adapt the hole-pose stds to this environment's recent success rate.

    Args:
        initial: starting ``(pos_std in m, ori_std in rad)`` (Table I "initial").
        increment: step per decision ``(m, rad)`` (Table I "increment").
        env_id: the environment this instance belongs to (recorded in the history).
        window: finished episodes per decision (non-overlapping windows).
        lower: window success rate below this -> one step easier, in [0, 1].
        upper: window success rate above this -> one step harder, in [0, 1], > ``lower``.
        adapt: axes that adapt, a subset of ``("pos", "ori")``; the others stay at ``initial``.
            The paper's hardware run: ``("ori",)``, increment 0.0025 rad, window 15.
        max_pos: cap on the position std in m (``None``: unbounded), >= ``initial[0]``.
        max_ori: cap on the tilt std in rad (``None``: unbounded), >= ``initial[1]``.

    Raises:
        ConfigError: a bad argument, naming its config key (``curriculum.window``,
            ``uncertainty.increment.ori``, ...).
    """

    _kind = "adaptive"

    def __init__(
        self,
        initial: tuple[float, float],
        increment: tuple[float, float],
        *,
        env_id: int = 0,
        window: int = DEFAULT_WINDOW_EPISODES,
        lower: float = DEFAULT_LOWER,
        upper: float = DEFAULT_UPPER,
        adapt: Sequence[str] = AXES,
        max_pos: float | None = None,
        max_ori: float | None = None,
    ) -> None:
        super().__init__(env_id, window)
        self.initial = tuple(
            _check_std(v, f"uncertainty.initial.{a}") for v, a in zip(initial, AXES, strict=True)
        )
        self.increment = tuple(
            _check_std(v, f"uncertainty.increment.{a}")
            for v, a in zip(increment, AXES, strict=True)
        )
        for key, value in (("curriculum.lower", lower), ("curriculum.upper", upper)):
            if isinstance(value, bool) or not isinstance(value, int | float) or not 0 <= value <= 1:
                raise ConfigError(key, f"must be a success rate in [0, 1], got {value!r}")
        if not lower < upper:
            raise ConfigError(
                "curriculum.lower", f"must be < curriculum.upper ({upper!r}), got {lower!r}"
            )
        self.lower, self.upper = float(lower), float(upper)
        if isinstance(adapt, str):
            raise ConfigError("curriculum.adapt", f"must be a list of axes, got {adapt!r}")
        adapt = list(adapt)
        for axis in adapt:
            if axis not in AXES:
                raise ConfigError("curriculum.adapt", f"unknown axis {axis!r}, expected {AXES}")
        if len(set(adapt)) != len(adapt):
            raise ConfigError("curriculum.adapt", f"lists an axis twice: {adapt!r}")
        self.adapt = tuple(a for a in AXES if a in adapt)
        maxima = []
        for axis, value, start in zip(AXES, (max_pos, max_ori), self.initial, strict=True):
            key = f"curriculum.max_{axis}"
            if value is not None:
                value = _check_std(value, key)
                if value < start:
                    raise ConfigError(
                        key, f"must be >= uncertainty.initial.{axis} ({start}), got {value}"
                    )
            maxima.append(value)
        self.max_pos, self.max_ori = maxima
        self._levels = [0, 0]

    def _value(self, i: int, level: int) -> float:
        value = max(0.0, round(self.initial[i] + level * self.increment[i], _DECIMALS))
        upper = (self.max_pos, self.max_ori)[i]
        return value if upper is None else min(value, upper)

    def current(self) -> tuple[float, float]:
        return self._value(0, self._levels[0]), self._value(1, self._levels[1])

    def _decide(self, rate: float) -> int:
        if rate < self.lower:
            return -1
        if rate > self.upper:
            return 1
        return 0

    def _apply(self, change: int) -> None:
        for i, axis in enumerate(AXES):
            if change == 0 or axis not in self.adapt or self.increment[i] == 0:
                continue
            value, upper = self._value(i, self._levels[i]), (self.max_pos, self.max_ori)[i]
            at_bound = value <= 0 if change < 0 else upper is not None and value >= upper
            if not at_bound:
                self._levels[i] += change

    def _settings(self) -> dict[str, Any]:
        return {
            "uncertainty.initial": list(self.initial),
            "uncertainty.increment": list(self.increment),
            "curriculum.window": self.window,
            "curriculum.lower": self.lower,
            "curriculum.upper": self.upper,
            "curriculum.adapt": list(self.adapt),
            "curriculum.max_pos": self.max_pos,
            "curriculum.max_ori": self.max_ori,
        }

    def _get_levels(self) -> list[int]:
        return list(self._levels)

    def _set_levels(self, levels: list[int]) -> None:
        if len(levels) != 2:
            raise ValueError(f"state_dict levels must be [k_pos, k_ori], got {levels!r}")
        self._levels = levels

    def __repr__(self) -> str:
        pos, ori = self.current()
        return (
            f"AdaptiveCurriculum(env_id={self.env_id}, pos_std={pos}, ori_std={ori}, "
            f"episodes={self.episodes}, adapt={self.adapt})"
        )


class FixedCurriculum(_WindowedCurriculum):
    """A constant difficulty (paper §V-C "without curriculum": the ``eval`` values).

    Args:
        pos_std: position std in m.
        ori_std: tilt std in rad.
        env_id: the environment this instance belongs to (recorded in the history).
        window: episodes per :attr:`history` record (the difficulty never changes).
        key: the config key the stds came from, for error messages.

    Raises:
        ConfigError: a negative or non-finite std, or a bad window, naming the key.
    """

    _kind = "fixed"

    def __init__(
        self,
        pos_std: float,
        ori_std: float,
        *,
        env_id: int = 0,
        window: int = DEFAULT_WINDOW_EPISODES,
        key: str = "uncertainty.eval",
    ) -> None:
        super().__init__(env_id, window)
        self._key = key
        self._stds = (_check_std(pos_std, f"{key}.pos"), _check_std(ori_std, f"{key}.ori"))

    def current(self) -> tuple[float, float]:
        return self._stds

    def _decide(self, rate: float) -> int:
        return 0

    def _apply(self, change: int) -> None:
        pass

    def _settings(self) -> dict[str, Any]:
        return {"curriculum.window": self.window, self._key: list(self._stds)}

    def _get_levels(self) -> list[int]:
        return []

    def _set_levels(self, levels: list[int]) -> None:
        if levels:
            raise ValueError(f"a fixed curriculum has no levels, got {levels!r}")

    def __repr__(self) -> str:
        return f"FixedCurriculum(env_id={self.env_id}, stds={self._stds}, episodes={self.episodes})"


def _get(cfg: Any, key: str) -> Any:
    """``cfg.key`` for a DictConfig or dataclass, ``cfg[key]`` for a mapping."""
    return cfg[key] if isinstance(cfg, Mapping) else getattr(cfg, key)


def make_curriculum(curriculum_cfg: Any, uncertainty_cfg: Any, env_id: int) -> Curriculum:
    """Build environment ``env_id``'s curriculum from the ``curriculum`` and ``uncertainty``
    config groups (a DictConfig, a :class:`~rfl.curriculum.config.CurriculumConfig` /
    ``UncertaintyConfig`` dataclass, or plain dicts).

    Raises:
        ConfigError: an unknown ``curriculum.name`` or ``curriculum.level``, or a bad value.
    """
    c, u = curriculum_cfg, uncertainty_cfg

    def pair(row: str) -> tuple[float, float]:
        node = _get(u, row)
        return _get(node, "pos"), _get(node, "ori")

    name = _get(c, "name")
    if name == "adaptive":
        max_pos, max_ori = _get(c, "max_pos"), _get(c, "max_ori")
        return AdaptiveCurriculum(
            pair("initial"),
            pair("increment"),
            env_id=env_id,
            window=_get(c, "window"),
            lower=_get(c, "lower"),
            upper=_get(c, "upper"),
            adapt=[str(a) for a in _get(c, "adapt")],
            max_pos=max_pos,
            max_ori=max_ori,
        )
    if name == "fixed":
        level = _get(c, "level")
        if level not in ("eval", "initial"):
            raise ConfigError("curriculum.level", f"must be 'eval' or 'initial', got {level!r}")
        return FixedCurriculum(
            *pair(level), env_id=env_id, window=_get(c, "window"), key=f"uncertainty.{level}"
        )
    raise ConfigError("curriculum.name", f"must be 'adaptive' or 'fixed', got {name!r}")
