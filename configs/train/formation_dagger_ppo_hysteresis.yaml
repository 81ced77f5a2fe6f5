# PPO from the DAgger shared policy (results/train/formation_dagger/model.zip, init_from), as in
# formation_dagger_ppo.yaml, with one change: every command passes the thesis controller's own
# anti-shake rule (action.dead_zone_memory: 2, baselines/learned/dead_zone.py) instead of the
# memoryless dead zone. A component is zeroed while it and the robot's last two outputs sum to
# less than 0.02 m/s, so a robot at rest starts at 0.02 m/s but a moving one stops only near
# 0.007 m/s: with ideal scans (thesis/basic_4) the memoryless rule freezes ~0.04 m edge errors
# in place. Validation on 10 churn episodes (seeds 10000-10009). Shipped as
# learned:formation_dagger_ppo_hysteresis.
name: formation_dagger_ppo_hysteresis
description: MaskedPPO from the DAgger shared policy (init_from) acting through the thesis controller's anti-shake rule (dead zone with a memory of 2 outputs), critic warm-up 300k rows, root error term, 1.5M rows.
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
network: {net_arch: [256, 256], activation: tanh, log_std_init: -3.0}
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
