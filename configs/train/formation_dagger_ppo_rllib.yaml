# formation_dagger_ppo_explore.yaml on RLlib (`formation-env train --backend rllib`,
# baselines/learned/rllib_backend.py): the same start, rule, exploration, warm-up, budget and
# hyperparameters, so that its model is benchmarked beside the SB3 one. What differs, and why:
# - init_from loads the DAgger model's actor and critic into RLlib's module and folds its
#   observation statistics into their first layers (baselines/learned/rllib_start.py): RLlib
#   has no VecNormalize. So the statistics stay the start's (SB3 keeps updating them) and the
#   clip at clip_obs is not applied (on the DAgger policy's own training episodes no number
#   passes it). normalize.observations: true means exactly that here.
# - normalize.rewards: SB3 VecNormalize's reward scaling (running std of the discounted
#   return, idle slots counted as SB3's rows count them) per training world instead of one
#   over all 8 worlds' rows (baselines/learned/rllib_env.py ReturnScaler).
# - critic_warmup: the first 300k rows' iterations train the critic only, the actor's
#   parameters taking no gradient (SB3's freeze_actor); rounded to whole iterations (12288 rows).
# - batch_size is RLlib's minibatch in agent steps (robots present), SB3's in active rows.
# - RLlib samples with its own generator: the episodes are the same scenario's, not the same draws.
name: formation_dagger_ppo_rllib
description: formation_dagger_ppo_explore on RLlib's PPO; from the DAgger shared policy (init_from, statistics folded in), the thesis's anti-shake rule, log std -1, critic warm-up 300k rows, root error term, 1.5M rows.
task: formation
scenario: train/scenarios/churn_train.yaml
scenario_overrides: [task.error_root_weight=1.0]
num_worlds: 8
observation: {encoding: objects_range, objects: 6}
action: {scale: 0.2, dead_zone: 0.02, dead_zone_memory: 2}
init_from: results/train/formation_dagger/model.zip
critic_warmup: 300000
hyperparameters:
  n_steps: 128           # env steps per iteration and world: 128 x 8 = 1024 env steps, 12288 rows
  batch_size: 1024
  n_epochs: 5
  learning_rate: 5.0e-5
  gamma: 0.99
  gae_lambda: 0.95
  clip_range: 0.1
  ent_coef: 0.0
network: {net_arch: [256, 256], activation: tanh, log_std_init: -1.0}
normalize: {observations: true, rewards: true, clip_obs: 10.0}
total_timesteps: 1500000
seed: 0
torch_threads: 1
evaluation:
  every: 500000
  churn: train/scenarios/churn_eval.yaml
  validation_seeds: [10000, 10010]
  test_seeds: [20000, 20020]
  scenarios: [thesis/basic_4, thesis/addition, thesis/extraction]
checkpoint: {every: 500000, keep: 2}
