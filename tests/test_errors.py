"""Every exception class rfl defines derives from :class:`rfl.errors.RflError`."""

from __future__ import annotations

import ast
import importlib
from pathlib import Path

from rfl.errors import RflError

RFL = Path(__file__).resolve().parent.parent / "rfl"


def exception_classes() -> list[tuple[str, str]]:
    """(module, class) of every ``class ...Error`` / ``...Exception`` defined under rfl/."""
    found = []
    for path in sorted(RFL.rglob("*.py")):
        module = ".".join(path.relative_to(RFL.parent).with_suffix("").parts)
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ClassDef) and node.name.endswith(("Error", "Exception")):
                found.append((module.removesuffix(".__init__"), node.name))
    return found


def test_every_rfl_exception_is_an_rfl_error():
    classes = exception_classes()
    names = {name for _, name in classes}
    # The scan sees the exceptions it must (a scan that finds nothing would pass).
    assert {"NonFiniteActionError", "IKNotConvergedError", "SweepJobError", "MJCFError"} <= names
    outside = [
        f"{module}.{name}"
        for module, name in classes
        if not issubclass(getattr(importlib.import_module(module), name), RflError)
    ]
    assert not outside, outside


def test_the_other_bases_are_kept():
    from hydra.errors import CompactHydraException

    from rfl.control.kinematics import IKNotConvergedError
    from rfl.residual import NonFiniteActionError
    from rfl.sweep.jobs import SweepJobError

    assert issubclass(NonFiniteActionError, ValueError)
    assert issubclass(IKNotConvergedError, RuntimeError)
    assert issubclass(SweepJobError, CompactHydraException)
    assert issubclass(SweepJobError, RuntimeError)
