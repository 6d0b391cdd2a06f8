"""A zero residual reproduces the plain controller bit-for-bit, in every mode but scratch."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from rfl.config import compose_config
from rfl.evaluate import evaluate
from rfl.residual import MODES, make_residual
from rfl.residual.base import NonFiniteActionError, ResidualCommand

RESIDUAL_MODES = ["effort", "wrench", "joint_feedback", "pose_feedback", "hybrid"]


def _evaluate(tmp_path, residual: str, policy: str = "zero", extra=()):
    out = tmp_path / f"{residual}_{policy}"
    cfg = compose_config(
        [
            f"residual={residual}",
            f"policy={policy}",
            "uncertainty=both",
            "seed=3",
            "episodes=2",
            "trace=true",
            *extra,
        ],
        config_name="evaluate",
    )
    evaluate(cfg, out)
    return out


@pytest.fixture(scope="module")
def baseline(tmp_path_factory):
    return _evaluate(tmp_path_factory.mktemp("none"), "none")


@pytest.mark.slow
@pytest.mark.parametrize("mode", RESIDUAL_MODES)
def test_zero_policy_is_bit_for_bit_the_plain_controller(tmp_path, baseline, mode):
    out = _evaluate(tmp_path, mode)
    assert (out / "trace.csv").read_bytes() == (baseline / "trace.csv").read_bytes()
    # episodes.csv: identical but for the wall-clock column.
    got = pd.read_csv(out / "episodes.csv").drop(columns="wall_s")
    want = pd.read_csv(baseline / "episodes.csv").drop(columns="wall_s")
    pd.testing.assert_frame_equal(got, want)


@pytest.mark.slow
def test_a_nonzero_policy_changes_the_episode(tmp_path, baseline):
    out = _evaluate(tmp_path, "hybrid", "constant", ["policy.value=0.3"])
    assert (out / "trace.csv").read_bytes() != (baseline / "trace.csv").read_bytes()


@pytest.mark.parametrize("name", sorted(MODES))
def test_outputs_are_bounded_by_the_scale(name):
    cls = MODES[name]
    dim = cls.__new__(cls).dim
    scale = np.linspace(0.5, 2.0, dim)
    mode = make_residual(name, list(scale))
    command = ResidualCommand()
    rng = np.random.default_rng(0)
    for _ in range(50):
        mode.split(rng.normal(0, 10, size=dim), command)  # far outside [-1, 1]
        for array in (command.d_q, command.d_pose, command.d_tau, command.d_wrench):
            assert np.all(np.isfinite(array))
        produced = np.concatenate([command.d_tau, command.d_q, command.d_pose, command.d_wrench])
        bound = scale.max() if dim else 0.0  # residual=none produces nothing
        assert np.max(np.abs(produced)) <= bound + 1e-12
    assert mode.action_spec().shape == (dim,)
    assert len(mode.units) == dim


def test_non_finite_actions_are_refused():
    mode = make_residual("effort", [1.0] * 7)
    with pytest.raises(NonFiniteActionError):
        mode.split(np.array([np.nan, 0, 0, 0, 0, 0, 0]), ResidualCommand())


def test_wrong_scale_length_names_the_mode():
    with pytest.raises(ValueError, match="hybrid"):
        make_residual("hybrid", [1.0] * 7)
