"""The TorchRL modules over the plain models: one set of weights, the same outputs."""

from __future__ import annotations

import pytest
import torch
from tensordict import TensorDict
from torchrl.envs.utils import ExplorationType, set_exploration_type

from rfl.learn.models import RecurrentActorCritic, VisionActorCritic, log_prob
from rfl.learn.modules import (
    ACTION_KEY,
    IS_INIT_KEY,
    LOC_KEY,
    LOG_PROB_KEY,
    LOG_STD_KEY,
    OBSERVATION_KEY,
    PIXELS_KEY,
    RECURRENT_STATE_KEYS,
    VALUE_KEY,
    actor_value_operator,
)

OBS_DIM, ACTION_DIM, IMAGE = 14, 5, (36, 36, 3)


def _gen(seed: int) -> torch.Generator:
    return torch.Generator().manual_seed(seed)


def _model(kind: str = "recurrent", privileged: int = 2):
    torch.manual_seed(0)
    if kind == "vision":
        model = VisionActorCritic(OBS_DIM, ACTION_DIM, IMAGE, 16, 32, privileged_dim=privileged)
    else:
        model = RecurrentActorCritic(OBS_DIM, ACTION_DIM, 32, 32, privileged_dim=privileged)
    model.obs_norm.enabled = True
    with torch.no_grad():
        torch.nn.init.normal_(model.actor_head[2].weight, std=0.5)
        model.obs_norm.update(2.0 * torch.randn(100, OBS_DIM, generator=_gen(1)))
    return model


def test_the_operator_holds_the_models_own_parameters():
    model = _model()
    operator = actor_value_operator(model)
    assert {id(p) for p in operator.parameters()} == {id(p) for p in model.parameters()}
    policy, value = operator.get_policy_operator(), operator.get_value_head()
    assert {id(p) for p in value.parameters()} == {id(p) for p in model.critic_head.parameters()}
    assert not {id(p) for p in value.parameters()} & {id(p) for p in policy.parameters()}


def test_step_mode_equals_model_step_and_carries_the_state():
    model = _model()
    operator = actor_value_operator(model)
    T, B = 6, 3
    obs = torch.randn(T, B, OBS_DIM, generator=_gen(2))
    starts = torch.zeros(T, B, dtype=torch.bool)
    starts[0] = True
    starts[3, 1] = True  # a reset in one column
    state = model.initial_state(B)
    carried = {key: torch.zeros(B, 32) for key in RECURRENT_STATE_KEYS}
    with torch.no_grad(), set_exploration_type(ExplorationType.DETERMINISTIC):
        for t in range(T):
            mean, log_std, value, state = model.step(obs[t], state, starts[t])
            td = TensorDict(
                {OBSERVATION_KEY: obs[t], IS_INIT_KEY: starts[t, :, None], **carried}, [B]
            )
            td = operator(td)
            assert torch.equal(td[ACTION_KEY], mean) and torch.equal(td[LOC_KEY], mean)
            assert torch.equal(td[LOG_STD_KEY], log_std)
            assert torch.equal(td[VALUE_KEY].squeeze(-1), value)
            carried = {key: td["next", key] for key in RECURRENT_STATE_KEYS}
            assert torch.equal(carried["recurrent_state_h"], state[0])
            assert torch.equal(carried["recurrent_state_c"], state[1])


def test_a_sampled_action_carries_its_log_probability():
    model = _model()
    operator = actor_value_operator(model)
    obs = torch.randn(4, OBS_DIM, generator=_gen(3))
    with torch.no_grad(), set_exploration_type(ExplorationType.RANDOM):
        td = operator(TensorDict({OBSERVATION_KEY: obs}, [4]))
    mean, log_std, _, _ = model.step(obs, model.initial_state(4))
    assert not torch.equal(td[ACTION_KEY], mean)
    torch.testing.assert_close(td[LOG_PROB_KEY], log_prob(mean, log_std, td[ACTION_KEY]))


@pytest.mark.parametrize("kind", ["recurrent", "vision"])
def test_sequence_mode_equals_evaluate_sequence(kind):
    """(T, B) time first, resets where is_init; the critic head reads what the actor's pass
    of the trunk left in the tensordict (one trunk pass)."""
    model = _model(kind)
    operator = actor_value_operator(model)
    T, B = 7, 4
    obs = torch.randn(T, B, OBS_DIM, generator=_gen(4))
    starts = torch.rand(T, B, generator=_gen(5)) < 0.2
    starts[0] = True
    td = TensorDict({OBSERVATION_KEY: obs, IS_INIT_KEY: starts.unsqueeze(-1)}, [T, B])
    plain_obs = obs
    if kind == "vision":
        pixels = torch.randint(0, 256, (T, B, *IMAGE), generator=_gen(6), dtype=torch.uint8)
        td.set(PIXELS_KEY, pixels)
        plain_obs = {"pixels": pixels, "state": obs}
    mean, log_std, values = model.evaluate_sequence(plain_obs, model.initial_state(B), starts)
    dist = operator.get_policy_operator().get_dist(td)
    operator.get_value_head()(td)
    assert torch.equal(dist.loc, mean) and torch.equal(dist.log_std, log_std)
    assert torch.equal(td[VALUE_KEY].squeeze(-1), values)
    assert dist.loc.requires_grad and td[VALUE_KEY].requires_grad
