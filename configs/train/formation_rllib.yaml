# Task formation with `formation-env train --backend rllib` (baselines/learned/rllib_backend.py):
# RLlib's PPO on Ray, the same settings as formation.yaml but without normalisation, which the
# RLlib backend does not map (it refuses a config that asks for it). Rows: 8 worlds x 12 slots
# per env step; total_timesteps counts rows, as the SB3 backend does.
name: formation_rllib
description: Shared policy, RLlib PPO, 8 worlds x 12 slots, [128, 128] tanh, objects encoding, no normalisation.
task: formation
algorithm: masked_ppo
scenario: train/scenarios/churn_train.yaml
num_worlds: 8
observation: {encoding: objects, objects: 6}
hyperparameters:
  n_steps: 128           # env steps per iteration and world: train batch 128 x 8 = 1024 env steps
  batch_size: 1024       # RLlib minibatch (agent steps)
  n_epochs: 5
  learning_rate: 3.0e-4
  gamma: 0.99
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.0
network: {net_arch: [128, 128], activation: tanh, log_std_init: -1.0}
normalize: {observations: false, rewards: false, clip_obs: 10.0}
total_timesteps: 3000000
seed: 0
torch_threads: 1
evaluation:
  every: 1500000
  churn: train/scenarios/churn_eval.yaml
  validation_seeds: [10000, 10003]
  test_seeds: [20000, 20020]
  scenarios: [thesis/basic_4, thesis/addition, thesis/extraction]
checkpoint: {every: 1500000, keep: 2}
