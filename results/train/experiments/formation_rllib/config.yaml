name: formation
description: Shared policy, MaskedPPO, 8 worlds x 12 slots, [128, 128] tanh, objects
  encoding; compared with the thesis controller.
task: formation
scenario: train/scenarios/churn_train.yaml
scenario_overrides: []
num_worlds: 8
observation:
  encoding: objects
  objects: 6
hyperparameters:
  n_steps: 128
  batch_size: 1024
  n_epochs: 5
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
normalize:
  observations: true
  rewards: true
  clip_obs: 10.0
total_timesteps: 3000000
seed: 0
torch_threads: 1
evaluation:
  every: 1500000
  churn: train/scenarios/churn_eval.yaml
  validation_seeds:
  - 10000
  - 10003
  test_seeds:
  - 20000
  - 20020
  scenarios:
  - thesis/basic_4
  - thesis/addition
  - thesis/extraction
checkpoint:
  every: 1500000
  keep: 2
