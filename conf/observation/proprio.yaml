# Paper §V-C: tcp position relative to the first contact, Euler angles, contact wrench in
# the end-effector frame (rfl/learn/observations.py). LSTM actor-critic.
defaults:
  - observation_schema
name: proprio
