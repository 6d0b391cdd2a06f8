"""The recurrent actor-critic of the contact experiments (paper §V-C, Fig. 4).

An MLP encoder, one LSTM shared by the actor and the critic, an actor head (the mean of a
diagonal Gaussian, :mod:`rfl.learn.gaussian`) and a critic head (the value). The trunk
(encoder + LSTM) and the heads are separate methods so that the TorchRL modules of the
learner (:mod:`rfl.learn.modules`) run the same code on the same weights.
"""

from __future__ import annotations

import itertools

import torch
from torch import Tensor, nn

from rfl.checks import check_sizes
from rfl.learn.actor_critic import (
    CRITIC_OUT_GAIN,
    HIDDEN_GAIN,
    ActorCritic,
    State,
    check_log_std,
    check_privileged,
    critic_input,
    head,
    init_layer,
    init_lstm,
    plain_forward,
)
from rfl.learn.gaussian import DEFAULT_INIT_LOG_STD
from rfl.learn.normalization import ObservationNorm


class RecurrentActorCritic(ActorCritic):
    """MLP encoder -> LSTM shared by actor and critic -> actor and critic heads (Fig. 4).

    Layers (tanh activations: bounded features whatever the wrench's magnitude)::

        obs (obs_dim) -> Linear(hidden) -> tanh -> LSTM(lstm_hidden) -> h
        actor:  h -> Linear(hidden) -> tanh -> Linear(action_dim)  [zero init] = mean
        critic: h -> Linear(hidden) -> tanh -> Linear(1)           [gain 1]    = value

    With ``privileged_dim`` P > 0 the encoder reads ``obs[..., :D - P]`` and the critic head
    ``concat(h, obs[..., D - P:])`` (see :mod:`rfl.learn.models`).

    Args:
        obs_dim: observation size D (privileged entries included).
        action_dim: action size A.
        hidden: width of the encoder and of each head's hidden layer.
        lstm_hidden: LSTM state size H.
        init_log_std: initial (state-independent) log standard deviation of every action dim.
        privileged_dim: P, the trailing critic-only entries of ``obs`` (0: none).
        normalize_observations: normalise ``obs`` by running statistics first
            (:class:`rfl.learn.normalization.ObservationNorm`, ``model.obs_norm``).
    """

    def __init__(
        self,
        obs_dim: int,
        action_dim: int,
        hidden: int = 64,
        lstm_hidden: int = 64,
        init_log_std: float = DEFAULT_INIT_LOG_STD,
        privileged_dim: int = 0,
        normalize_observations: bool = False,
    ) -> None:
        super().__init__()
        check_sizes(
            {
                "model.obs_dim": obs_dim,
                "model.action_dim": action_dim,
                "model.hidden": hidden,
                "model.lstm_hidden": lstm_hidden,
            }
        )
        check_log_std(init_log_std)
        self.obs_dim = obs_dim
        self.policy_dim = check_privileged("model.obs_dim", obs_dim, privileged_dim)
        self.action_dim = action_dim
        self.lstm_hidden = lstm_hidden
        self.encoder = nn.Sequential(
            init_layer(nn.Linear(self.policy_dim, hidden), HIDDEN_GAIN), nn.Tanh()
        )
        self.lstm = nn.LSTM(hidden, lstm_hidden)
        init_lstm(self.lstm, HIDDEN_GAIN)
        self.actor_head = head(lstm_hidden, hidden, action_dim, nn.Tanh, 0.0)
        self.critic_head = head(lstm_hidden + privileged_dim, hidden, 1, nn.Tanh, CRITIC_OUT_GAIN)
        self.actor_log_std = nn.Parameter(torch.full((action_dim,), float(init_log_std)))
        self.obs_norm = ObservationNorm(obs_dim, normalize_observations)

    def initial_state(self, batch: int) -> State:
        """Zero ``(h, c)``, each (batch, lstm_hidden), on the model's device and dtype."""
        w = self.lstm.weight_hh_l0
        zeros = torch.zeros(batch, self.lstm_hidden, dtype=w.dtype, device=w.device)
        return (zeros, zeros.clone())

    @staticmethod
    def _reset(state: State, start: Tensor | None) -> State:
        if start is None:
            return state
        keep = ~start.to(torch.bool).unsqueeze(-1)
        return tuple(torch.where(keep, s, torch.zeros_like(s)) for s in state)

    # ---- the trunk ------------------------------------------------------------------------

    def trunk_step(
        self, obs: Tensor, state: State, episode_start: Tensor | None = None
    ) -> tuple[Tensor, Tensor, State]:
        """One step of the trunk: obs (B, D) -> features h (B, H), critic input, (h, c).

        The critic input is ``h`` with the normalised privileged tail appended (if any).
        """
        obs = self.obs_norm.forward(obs)
        h, c = self._reset(state, episode_start)
        lstm = self.lstm
        # One LSTM cell on nn.LSTM's own weights: ~25 us against ~85 us for nn.LSTM's
        # sequence call at batch 1 (same math; equal to trunk_sequence to ~1e-7).
        h1, c1 = torch.lstm_cell(
            plain_forward(self.encoder, obs[..., : self.policy_dim]),
            (h, c),
            lstm.weight_ih_l0,
            lstm.weight_hh_l0,
            lstm.bias_ih_l0,
            lstm.bias_hh_l0,
        )
        return h1, critic_input(h1, obs, self.policy_dim), (h1, c1)

    def trunk_sequence(
        self, obs: Tensor, initial_state: State, episode_starts: Tensor
    ) -> tuple[Tensor, Tensor, State]:
        """The trunk over sequences, time first: obs (T, B, D) -> features (T, B, H), the
        critic input (T, B, H + P) and the state after the last step.

        The LSTM runs in one call over each stretch of time without a reset in any column,
        so a batch without resets costs one LSTM call; the state is zeroed at each reset.
        """
        obs = self.obs_norm(obs)
        T = obs.shape[0]
        starts = episode_starts.to(torch.bool)
        x = self.encoder(obs[..., : self.policy_dim])
        h, c = initial_state
        # Segment boundaries: t = 0 and every t > 0 where some column resets.
        cuts = [0, *(1 + torch.nonzero(starts[1:].any(dim=1)).flatten()).tolist(), T]
        outs: list[Tensor] = []
        for t0, t1 in itertools.pairwise(cuts):
            if t1 <= t0:
                continue
            h, c = self._reset((h, c), starts[t0])
            out, (h1, c1) = self.lstm(x[t0:t1], (h.unsqueeze(0), c.unsqueeze(0)))
            h, c = h1[0], c1[0]
            outs.append(out)
        features = torch.cat(outs, dim=0)
        return features, critic_input(features, obs, self.policy_dim), (h, c)

    # ---- the plain path -------------------------------------------------------------------

    @torch.inference_mode()
    def step(
        self, obs: Tensor, state: State, episode_start: Tensor | None = None
    ) -> tuple[Tensor, Tensor, Tensor, State]:
        """One policy step (rollouts; under ``torch.inference_mode``: no autograd, and the
        outputs are inference tensors).

        Args:
            obs: (B, obs_dim).
            state: ``(h, c)``, each (B, lstm_hidden), after the previous step.
            episode_start: (B,) bool, true where ``obs`` starts a new episode (the state is
                reset to zeros first); None: no resets.

        Returns:
            mean (B, A), log_std (B, A), value (B,), new state ``(h, c)``.
        """
        features, critic_in, state = self.trunk_step(obs, state, episode_start)
        mean = plain_forward(self.actor_head, features)
        value = plain_forward(self.critic_head, critic_in).squeeze(-1)
        # An expanded view of a parameter keeps requires_grad even under no_grad: detach.
        return mean, self.log_std_like(mean).detach(), value, state

    def evaluate_sequence(
        self, obs: Tensor, initial_state: State, episode_starts: Tensor
    ) -> tuple[Tensor, Tensor, Tensor]:
        """The forward over sequences (with autograd).

        Args:
            obs: (T, B, obs_dim).
            initial_state: ``(h, c)``, each (B, lstm_hidden): the state before ``obs[0]``.
            episode_starts: (T, B) bool, true where ``obs[t]`` starts a new episode.

        Returns:
            mean (T, B, A), log_std (T, B, A), values (T, B).
        """
        features, critic_in, _ = self.trunk_sequence(obs, initial_state, episode_starts)
        mean = self.actor_head(features)
        value = self.critic_head(critic_in).squeeze(-1)
        return mean, self.log_std_like(mean), value
