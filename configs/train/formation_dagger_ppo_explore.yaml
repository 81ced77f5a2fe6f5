# formation_dagger_ppo_hysteresis.yaml with one change, chosen on validation seeds by the
# ablation (benchmarks/shared_policy_ablation.py, results/train/ablation/): PPO explores at
# log std -1, exp(-1) x 0.2 = 0.074 m/s per command component, instead of -3 (0.010 m/s). From
# a good start, noise wider than the dead zone lets PPO find corrections the narrow noise never
# tries. Shipped as learned:formation_dagger_ppo_explore.
name: formation_dagger_ppo_explore
description: MaskedPPO from the DAgger shared policy (init_from) through the thesis's anti-shake rule, exploring at exp(-1) x 0.2 = 0.074 m/s per component; critic warm-up 300k rows, root error term, 1.5M rows.
task: formation
scenario: train/scenarios/churn_train.yaml
scenario_overrides: [task.error_root_weight=1.0]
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
