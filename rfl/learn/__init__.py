"""Learning: actor-critic models, PPO, rollouts and the training loop (paper §V)."""
