"""One process at a time in a run directory.

Two processes training into one directory (a sweep relaunched while its first launch still
runs, a Slurm job submitted twice) would interleave their checkpoints and tables. The run
holds an exclusive ``flock`` on ``<run_dir>/.lock`` from before it touches anything until it
ends; a second process fails at once with a message naming the holder, before it has
written anything there (``rfl.run`` writes its records only once it holds the lock). A
directory that cannot be written (permissions, a read-only mount) fails with
:class:`RunDirReadOnlyError` (``rfl.run`` still skips a finished run there). The kernel releases
the lock when its holder dies, even by SIGKILL, so a killed run resumes without clean-up.
The file itself stays (removing it would race with a process about to lock it). On a file
system without ``flock`` (some Lustre mounts: ``noflock``) the run warns and goes on
unlocked.
"""

from __future__ import annotations

import errno
import fcntl
import os
import socket
import sys
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from rfl.errors import RunDirError

LOCK = ".lock"
_UNSUPPORTED = frozenset({errno.ENOLCK, errno.ENOSYS, errno.EOPNOTSUPP, errno.EINVAL})


_READ_ONLY = frozenset({errno.EACCES, errno.EPERM, errno.EROFS})


class RunInUseError(RunDirError, RuntimeError):
    """Another live process holds the run directory's lock."""


class RunDirReadOnlyError(RunDirError, PermissionError):
    """The run directory (or its lock file) cannot be created or written."""


@contextmanager
def run_lock(run_dir: Path) -> Iterator[None]:
    """Hold ``run_dir``'s lock for the ``with`` block.

    Raises:
        RunInUseError: another process holds it (the message names its host and pid).
        RunDirReadOnlyError: the directory or its lock file cannot be created or written.
    """
    path = Path(run_dir) / LOCK
    try:
        Path(run_dir).mkdir(parents=True, exist_ok=True)
        fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
    except OSError as error:
        if error.errno not in _READ_ONLY:
            raise
        raise RunDirReadOnlyError(
            f"cannot write in {run_dir} ({error.strerror}: {error.filename}): make it "
            f"writable or choose another hydra.run.dir"
        ) from None
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            holder = os.pread(fd, 200, 0).decode(errors="replace").strip() or "unknown"
            raise RunInUseError(
                f"{run_dir} is in use by another process ({holder}); wait for it to end or "
                f"stop it, then relaunch (the run resumes from its checkpoint)"
            ) from None
        except OSError as error:
            if error.errno not in _UNSUPPORTED:
                raise
            print(
                f"[rfl.run] warning: cannot lock {path} ({error.strerror}); running unlocked: "
                f"do not start a second process in this directory",
                file=sys.stderr,
            )
        os.ftruncate(fd, 0)
        os.pwrite(fd, f"host {socket.gethostname()} pid {os.getpid()}\n".encode(), 0)
        yield
    finally:
        os.close(fd)  # releases the lock
