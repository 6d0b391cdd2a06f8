# PPO. The paper trains with "the PyTorch PPO implementation" of Kostrikov
# (pytorch-a2c-ppo-acktr) and gives no hyperparameters; the defaults are that
# implementation's MuJoCo command (README: --use-gae --lr 3e-4 --entropy-coef 0
# --value-loss-coef 0.5 --ppo-epoch 10 --num-mini-batch 32 --gamma 0.99 --gae-lambda 0.95
# --use-linear-lr-decay --use-proper-time-limits) and its argument defaults. Each value's
# source is on its line; docs/deviations.md lists where rfl differs. The critic warm-up
# length (paper: 50 episodes) comes from the scale group.
defaults:
  - algo_schema
name: ppo
gamma: 0.99               # MuJoCo command (--gamma 0.99)
gae_lambda: 0.95          # MuJoCo command (--use-gae --gae-lambda 0.95)
clip_epsilon: 0.2         # implementation default (--clip-param 0.2)
entropy_coef: 0.0         # MuJoCo command (--entropy-coef 0)
value_coef: 0.5           # MuJoCo command (--value-loss-coef 0.5)
lr: 3.0e-4                # MuJoCo command (--lr 3e-4)
lr_schedule: linear       # MuJoCo command (--use-linear-lr-decay): to 0 over the run's training episodes
adam_eps: 1.0e-5          # implementation default (--eps 1e-5)
max_grad_norm: 0.5        # implementation default (--max-grad-norm 0.5)
epochs: 10                # MuJoCo command (--ppo-epoch 10)
# MuJoCo command (--num-mini-batch 32). A minibatch is a set of whole episodes (the LSTM
# replays each from its first step, as Kostrikov's recurrent generator replays whole
# rollouts), so at most one minibatch per episode: 16 episodes per update give 16
# minibatches of one episode (~100-200 policy steps; the command's are 2048 / 32 = 64).
num_minibatches: 32       # MuJoCo command (--num-mini-batch 32), at most one per episode (above)
normalize_advantages: true   # implementation (advantages standardised over the batch)
target_kl: null              # implementation: none
normalize_observations: true # implementation's VecNormalize: running mean/var, clip 10
normalize_returns: true      # VecNormalize: rewards / running std of the discounted return, clip 10
clip_value_loss: true        # implementation default (use_clipped_value_loss=True, range clip_param)
