"""Adaptive domain randomisation over the hole's pose uncertainty (paper §V-C, Table I).

One :class:`Curriculum` per training environment: call ``update(success)`` after each of its
episodes and ``current()`` before each reset. Build it from config with
:func:`make_curriculum`.
"""

from __future__ import annotations

from rfl.curriculum.config import CurriculumConfig, register
from rfl.curriculum.curriculum import (
    AXES,
    HISTORY_COLUMNS,
    AdaptiveCurriculum,
    Curriculum,
    FixedCurriculum,
    WindowRecord,
    make_curriculum,
)

__all__ = [
    "AXES",
    "HISTORY_COLUMNS",
    "AdaptiveCurriculum",
    "Curriculum",
    "CurriculumConfig",
    "FixedCurriculum",
    "WindowRecord",
    "make_curriculum",
    "register",
]
