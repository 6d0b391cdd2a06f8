"""Exceptions raised by rfl, each naming what was wrong, and the command lines' error policy.

:func:`run_app` runs a Hydra app (``rfl.run``, ``rfl.evaluate``) so that every config error,
wherever it is caught (Hydra's composition: a group typo, an unknown key, a bad type;
:func:`rfl.config.validate`; a sweep job's config), ends the process with exit status 2
and one line naming the key, without a traceback.
"""

from __future__ import annotations

import os
import sys
from collections.abc import Callable


class RflError(Exception):
    """Base class of every error rfl raises on purpose."""


class ConfigError(RflError, ValueError):
    """A configuration value is missing, unknown or out of range.

    Attributes:
        key: the dotted config key at fault, e.g. ``"uncertainty.eval.pos"``.
        reason: what is wrong with it.
    """

    def __init__(self, key: str, message: str) -> None:
        self.key = key
        self.reason = message
        super().__init__(f"config key '{key}': {message}")


class RunDirError(RflError):
    """The run directory cannot be used: in use by another process, or not writable.

    ``rfl.run`` prints the message as one line and exits 1.
    """


class CheckpointError(RflError):
    """A checkpoint cannot be written or read; the message names the file and what to do.

    ``rfl.run`` prints it as one line and exits 1.
    """


class MJCFError(RflError, ValueError):
    """An MJCF file the project ships lacks what rfl reads from it (a body, a joint, an
    attribute) or has a form rfl does not model; the message names the file and element."""


CONFIG_ERROR_EXIT = 2
RUN_ERROR_EXIT = 1
_MARK = "RFL_SET_HYDRA_FULL_ERROR"
"""Set beside ``HYDRA_FULL_ERROR`` when rfl set it (not the user)."""


def _one_line(text: str) -> str:
    return " ".join(part.strip() for part in str(text).splitlines() if part.strip())


def as_config_error(error: BaseException) -> ConfigError | None:
    """``error`` as a :class:`ConfigError` naming its key, if it is a config error of rfl,
    Hydra (a missing option, a key the schema lacks, an unparsable override) or OmegaConf
    (a bad type); None for any other exception."""
    from hydra.errors import (
        ConfigCompositionException,
        MissingConfigException,
        OverrideParseException,
    )
    from omegaconf.errors import OmegaConfBaseException

    if isinstance(error, ConfigError):
        return error
    if isinstance(error, MissingConfigException) and error.missing_cfg_file:
        group, _, option = str(error.missing_cfg_file).rpartition("/")
        options = [o for o in (error.options or []) if not str(o).endswith("_schema")]
        if group:
            known = f"; options: {', '.join(options)}" if options else ""
            return ConfigError(group, f"no option '{option}'{known}")
    if isinstance(error, OverrideParseException):
        key = error.override.partition("=")[0].lstrip("+~") or error.override
        return ConfigError(key, f"cannot parse '{error.override}': {_one_line(error.message)}")
    cause = error.__cause__ if isinstance(error, ConfigCompositionException) else error
    if isinstance(cause, OmegaConfBaseException):
        key = getattr(cause, "full_key", None) or "?"
        return ConfigError(key, _one_line(str(cause).split("\n    full_key:")[0]))
    if isinstance(error, ConfigCompositionException):
        return ConfigError("?", _one_line(str(error)))
    return None


def exit_if_config_error(error: BaseException) -> None:
    """A command line's handler: print ``error``'s one line and exit 2 if it is a config
    error (:func:`config_error_line`); return for any other exception (the caller re-raises)."""
    line = config_error_line(error)
    if line is not None:
        print(line, file=sys.stderr)
        sys.exit(CONFIG_ERROR_EXIT)


def config_error_line(error: BaseException) -> str | None:
    """``error: config key '<key>': <what>`` for a config error (:func:`as_config_error`);
    None for any other exception."""
    converted = as_config_error(error)
    return None if converted is None else f"error: {_one_line(str(converted))}"


def run_app(app: Callable[[], object], help_page: Callable[[], str] | None = None) -> None:
    """Run the Hydra ``app`` with rfl's error policy (exit 2 on config errors, see above).

    ``help_page``: printed before Hydra's help when ``--help``/``-h`` is given.

    Hydra prints its own short report of an exception and exits 1; here it is asked to raise
    instead (``HYDRA_FULL_ERROR``, which child processes of a sweep inherit), config errors
    become one line and exit 2, a :class:`RunDirError` one line and exit 1, and any other
    exception its traceback and exit 1. A user's own ``HYDRA_FULL_ERROR=1`` still shows
    every traceback.
    """
    argv = sys.argv[1:]
    if help_page is not None and ("--help" in argv or "-h" in argv):
        print(help_page(), flush=True)
    ours = os.environ.get(_MARK) == "1"  # set by rfl in a parent process (a sweep's launcher)
    full = os.environ.get("HYDRA_FULL_ERROR") == "1" and not ours
    if not full:
        os.environ["HYDRA_FULL_ERROR"] = os.environ[_MARK] = "1"
    try:
        app()
    except Exception as error:
        if full:
            raise
        from hydra.errors import CompactHydraException

        line = config_error_line(error)
        missing = getattr(error, "missing_cfg_file", None)
        if line is not None and missing and ("-m" in argv or "--multirun" in argv):
            # Hydra's sweeper composes every job before the launcher sees them: the job is
            # the one with this option.
            group, _, option = str(missing).rpartition("/")
            line += f" (sweep jobs with {group}={option})"
        if line is not None:
            print(line, file=sys.stderr, flush=True)
            sys.exit(CONFIG_ERROR_EXIT)
        if isinstance(error, RunDirError | CompactHydraException):
            print(f"error: {_one_line(str(error))}", file=sys.stderr, flush=True)
            sys.exit(RUN_ERROR_EXIT)
        raise
