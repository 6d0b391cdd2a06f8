# PPO for the vision policy (Fig. 3): the implementation the paper trained with (Kostrikov's
# pytorch-a2c-ppo-acktr), with the optimisation settings of its README's command for image
# observations (Atari: --lr 2.5e-4 --clip-param 0.1 --num-mini-batch 4, --ppo-epoch 4 by
# default), whose CNN the paper's follows. The action is continuous, so the entropy bonus
# stays the MuJoCo command's 0 (the Atari command's 0.01 is for its categorical policy).
# Everything else as conf/algo/ppo.yaml; docs/deviations.md has the row.
defaults:
  - ppo
  - _self_
name: ppo_atari
lr: 2.5e-4                # Atari command (--lr 2.5e-4)
clip_epsilon: 0.1         # Atari command (--clip-param 0.1)
epochs: 4                 # implementation default (--ppo-epoch 4), the Atari command's
num_minibatches: 4        # Atari command (--num-mini-batch 4): 4 whole episodes a minibatch here
