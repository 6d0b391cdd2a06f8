# Paper §V-B: 84x84x3 RGB from the hand camera plus the end-effector position, Euler angles
# and wrench. CNN actor-critic.
defaults:
  - observation_schema
name: vision
