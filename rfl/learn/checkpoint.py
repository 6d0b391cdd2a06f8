"""Run checkpoints: tensors and plain values only, two generations, loaded without pickle code.

A checkpoint is a ``torch.save`` of a dict whose leaves are tensors, numbers, strings, bools,
None, lists and dicts, so that ``torch.load(..., weights_only=True)`` reads it: a crafted
file cannot run code (``weights_only=False`` would unpickle arbitrary objects).

:func:`save_checkpoint` writes the new file atomically and keeps the one before it as
``<name>.prev.pt``; :func:`load_checkpoint` falls back to that previous generation, with a
warning naming the file, when the latest is truncated, empty or otherwise unreadable. A full
disk is reported as such (torch's own message is "enforce fail at inline_container.cc").
"""

from __future__ import annotations

import errno
import sys
from pathlib import Path
from typing import Any

import torch

from rfl.errors import CheckpointError

__all__ = ["CheckpointError", "load_checkpoint", "previous_path", "save_checkpoint"]


def previous_path(path: Path) -> Path:
    """``checkpoint.pt`` -> ``checkpoint.prev.pt``: the generation before the latest."""
    return path.with_name(f"{path.stem}.prev{path.suffix}")


def _is_disk_full(error: BaseException) -> bool:
    if isinstance(error, OSError) and error.errno in (errno.ENOSPC, errno.EDQUOT):
        return True
    text = str(error).lower()
    return "no space left" in text or "file write failed" in text or "enforce fail" in text


def save_checkpoint(state: dict[str, Any], path: Path, keep_previous: bool = True) -> None:
    """Write ``state`` to ``path`` atomically; the file it replaces becomes the previous one
    (``keep_previous``) or is dropped.

    Raises:
        CheckpointError: the disk is full (or another write error), naming ``path``; the
            checkpoints already there are left as they were.
    """
    path = Path(path)
    tmp = path.with_name(f".{path.name}.tmp")
    try:
        torch.save(state, tmp)
    except (OSError, RuntimeError) as error:
        tmp.unlink(missing_ok=True)
        if _is_disk_full(error):
            raise CheckpointError(
                f"disk full: could not write the checkpoint {path}; free some space and "
                "relaunch the same command (it resumes from the last checkpoint written)"
            ) from None
        raise CheckpointError(f"could not write the checkpoint {path}: {error}") from None
    if keep_previous and path.exists():
        path.replace(previous_path(path))
    tmp.replace(path)


def _read(path: Path) -> dict[str, Any]:
    state = torch.load(path, weights_only=True, map_location="cpu")
    if not isinstance(state, dict):
        raise ValueError(f"holds a {type(state).__name__}, not a checkpoint dict")
    return state


def load_checkpoint(path: Path, required: tuple[str, ...] = ()) -> dict[str, Any] | None:
    """The latest readable generation of ``path``, or None if there is none at all.

    Args:
        path: the latest checkpoint (``checkpoint.pt``).
        required: keys a usable checkpoint must hold.

    Raises:
        CheckpointError: checkpoints exist but none can be read (one line naming them and
            what to do).
    """
    path = Path(path)
    candidates = [p for p in (path, previous_path(path)) if p.exists()]
    if not candidates:
        return None
    problems = []
    for candidate in candidates:
        try:
            state = _read(candidate)
            missing = [k for k in required if k not in state]
            if missing:
                raise ValueError(f"lacks {', '.join(missing)}")
        except Exception as error:  # truncated, empty, not a checkpoint, unsafe pickle
            reason = str(error).strip().splitlines()[0] if str(error).strip() else type(error)
            problems.append(f"{candidate} ({reason})")
            continue
        if problems:
            print(
                f"[rfl] warning: unreadable checkpoint {problems[0]}; resuming from {candidate}",
                file=sys.stderr,
            )
        return state
    raise CheckpointError(
        f"no usable checkpoint: {'; '.join(problems)}. Delete the run directory "
        f"{path.parent} (or move it aside) to start the run again"
    )
