# The shared policy of the ablation (benchmarks/shared_policy_ablation.py, results/train/ablation/)
# that meets every shared-policy target on its validation episodes: formation_dagger_ppo_hysteresis.yaml
# (PPO from the DAgger shared policy through the thesis's anti-shake rule, root error term,
# critic warm-up) with three changes:
# - exploration at log std -1: exp(-1) x 0.2 = 0.074 m/s per command component (not 0.010);
# - a centralised critic (MAPPO-style, network.critic: state): the critic reads the world's
#   state seen from the robot, the actor only its scan; the exported model is the actor alone;
# - the speed term task.effort_root_weight 0.25: 0.25 |a_i| per step. Without it the reward
#   ranks the controller plus a common 0.02 m/s drift above the controller itself, and the
#   wider exploration learns that drift (0.022 m/s), which fails 12- and 19-robot lattices.
# Chosen on validation seeds (the ablation's table) among speed weights 0.25, 0.5 and 1.0 and
# training seeds 0 and 1: the only run that meets every shared-policy target on the validation
# episodes. Training seed 0 of this config fails thesis/extraction there (0/5: it freezes a
# 3-robot triangle with one edge 8 cm long); seed 1 succeeds everywhere but still drifts
# (0.02 m/s): a speed weight of 0.25 does not rank the controller above a 0.01 m/s drift,
# 1.0 stops the drift on both seeds but has 1-2 validation episodes with a collision.
# Shipped as learned:formation_dagger_mappo.
name: formation_dagger_mappo
description: MaskedPPO from the DAgger shared policy (init_from) through the thesis's anti-shake rule, exploring at 0.074 m/s, centralised state critic, speed term 0.25 |a|, root error term, critic warm-up 300k rows, 1.5M rows.
task: formation
scenario: train/scenarios/churn_train.yaml
scenario_overrides: [task.error_root_weight=1.0, task.effort_root_weight=0.25]
num_worlds: 8
observation: {encoding: objects_range, objects: 6}
action: {scale: 0.2, dead_zone: 0.02, dead_zone_memory: 2}
init_from: results/train/formation_dagger/model.zip
critic_warmup: 300000
hyperparameters:
  n_steps: 128
  batch_size: 1024
  n_epochs: 5
  learning_rate: 5.0e-5
  gamma: 0.99
  gae_lambda: 0.95
  clip_range: 0.1
  ent_coef: 0.0
network: {net_arch: [256, 256], activation: tanh, log_std_init: -1.0, critic: state}
normalize: {observations: true, rewards: true, clip_obs: 10.0}
total_timesteps: 1500000
seed: 1
torch_threads: 1
evaluation:
  every: 500000
  churn: train/scenarios/churn_eval.yaml
  validation_seeds: [10000, 10010]
  test_seeds: [20000, 20020]
  scenarios: [thesis/basic_4, thesis/addition, thesis/extraction]
checkpoint: {every: 500000, keep: 2}
