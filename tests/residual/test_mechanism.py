"""Paper Fig. 1b, measured: a residual sized to shift the tcp 1 cm sideways in
"move to pre-insert pose".

Measured with ``python experiments/mechanism.py``, settled sideways displacement:

    mode             impedance   adaptive
    effort            10.04 mm    2.16 mm
    wrench             9.98 mm    2.17 mm
    joint_feedback     9.92 mm    9.98 mm
    pose_feedback      9.97 mm   10.04 mm

Against the fixed impedance (a spring) the force that a 1 cm offset needs also moves the
peg 1 cm: the action modes are not resisted beyond the stiffness. The adaptive controller
learns a feed-forward that cancels a persistent error, so the action residuals are
resisted (about 2 mm left) while the feedback residuals, which the controller believes,
still move the peg by 1 cm: the paper's expectation holds for the adaptive controller.
"""

from __future__ import annotations

import importlib.util
from pathlib import Path

import pytest

SCRIPT = Path(__file__).resolve().parents[2] / "experiments" / "mechanism.py"


def settled_displacements(controller: str) -> dict[str, float]:
    """``settled_displacements`` of the measurement script ``experiments/mechanism.py``."""
    spec = importlib.util.spec_from_file_location("mechanism", SCRIPT)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module.settled_displacements(controller)


@pytest.mark.slow
def test_fixed_impedance_moves_the_peg_1cm_in_every_mode():
    shifts = settled_displacements("impedance")
    for mode, shift in shifts.items():
        assert shift == pytest.approx(0.010, abs=0.001), mode


@pytest.mark.slow
def test_adaptive_impedance_resists_action_residuals_but_not_feedback_residuals():
    shifts = settled_displacements("adaptive")
    assert shifts["effort"] < 0.004
    assert shifts["wrench"] < 0.004
    assert shifts["joint_feedback"] == pytest.approx(0.010, abs=0.001)
    assert shifts["pose_feedback"] == pytest.approx(0.010, abs=0.001)
