# PPO from the DAgger shared policy (results/train/formation_dagger/model.zip, init_from): the
# actor and observation statistics start as the cloned policy (it acts exactly as that model at
# step 0), the critic learns alone for 300k rows (critic_warmup), then MaskedPPO with
# exploration below the dead zone (exp(-3) x 0.2 = 0.01 m/s) and the reward's root error term,
# which makes a centimetre of edge error cost 1e-2 per step. An experiment (what PPO does from
# a good start), not a shipped model; its results are in results/train/experiments/.
name: formation_dagger_ppo
description: MaskedPPO from the DAgger shared policy (init_from), critic warm-up 300k rows, root error term, 1.5M rows.
task: formation
scenario: train/scenarios/churn_train.yaml
scenario_overrides: [task.error_root_weight=1.0]
num_worlds: 8
observation: {encoding: objects_range, objects: 6}
action: {scale: 0.2, dead_zone: 0.02}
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
  validation_seeds: [10000, 10003]
  test_seeds: [20000, 20020]
  scenarios: [thesis/basic_4, thesis/addition, thesis/extraction]
checkpoint: {every: 500000, keep: 2}
