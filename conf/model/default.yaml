# The actor-critic's sizes (rfl/learn/models.py). One option serves both observations:
# observation=proprio builds the LSTM actor-critic (paper Fig. 4) from hidden and
# lstm_hidden, observation=vision the CNN one (paper §V-B) from latent and vision_hidden.
defaults:
  - model_schema
hidden: 64          # encoder width (proprio)
lstm_hidden: 64     # the LSTM shared by actor and critic (paper Fig. 4)
latent: 64          # vision: latent of the robot state
vision_hidden: 256  # vision: the actor's and critic's fully connected layers
init_log_std: -1.6  # initial action std e^-1.6 = 0.2 of the [-1, 1] action range
privileged_critic: false  # true: the critic also reads the hidden hole pose (not in the paper)
noise_hold_steps: 1  # exploration noise held this many policy steps (1: i.i.d., the usual PPO)
