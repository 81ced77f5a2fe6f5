# Resolved train config of the run in runs/join_far_history4 (task inline, overrides applied).
# Train it again: python train.py --config runs/join_far_history4/config.yaml --out DIR
name: join_far
description: PPO, 1M steps, [128, 128] tanh, VecNormalize; compared with the thesis
  controller.
task:
  name: join_far
  description: The learner starts 2-5 m from a settled formation, outside sensing
    range, and joins it.
  kind: join
  learner: nexus_1
  incumbents:
  - 3
  - 7
  start:
    mode: far
    offset:
    - 0.1
    - 0.4
    distance:
    - 2.0
    - 5.0
  noise_level:
  - 0.0
  - 1.0
  rotation_deg:
  - 15.0
  - 15.0
  max_time: 30.0
  end_on_collision: false
  success:
    tolerance: 0.05
    hold: 3.0
    min_neighbors: 2
    settle: 0.0
  reward:
    progress: 10.0
    error: 1.0
    displacement: 200.0
    edge_peak: 50.0
    collision: 5.0
    effort: 0.01
    time: 0.01
    hold: 0.1
    success: 20.0
  observation:
    history: 4
    last_action: true
    encoding: objects
    objects: 6
  others:
    name: thesis
    options: {}
    learner: null
  scenario: {}
task_overrides: []
algorithm: ppo
hyperparameters:
  n_steps: 2048
  batch_size: 256
  n_epochs: 10
  learning_rate: 0.0003
  gamma: 0.99
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.0
network:
  net_arch:
  - 128
  - 128
  activation: tanh
  log_std_init: -1.0
n_envs: 1
vec_env: auto
normalize:
  observations: true
  rewards: true
  clip_obs: 10.0
total_timesteps: 500000
seed: 0
torch_threads: 1
evaluation:
  every: 50000
  validation_seeds:
  - 10000
  - 10010
  test_seeds:
  - 20000
  - 20050
checkpoint:
  every: 100000
  keep: 3
