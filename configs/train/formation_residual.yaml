# A residual shared policy: every robot runs the thesis controller plus a learned correction
# (action.residual: thesis). The correction's output layer starts at zero, so step 0 is the
# controller exactly; a normalised action of 1 is 0.05 m/s of correction, and the initial
# exploration (log std -1.5: 0.011 m/s) is below the controller's RMS command (0.0145 m/s).
# The critic learns alone for the first 400k rows (critic_warmup) before the actor moves.
name: formation_residual
description: Thesis controller plus a MaskedPPO correction (scale 0.05 m/s, zero-initialised output), objects with ranges, critic warm-up 400k rows.
task: formation
scenario: train/scenarios/churn_train.yaml
num_worlds: 8
observation: {encoding: objects_range, objects: 6}
action: {scale: 0.05, residual: thesis}
critic_warmup: 400000
hyperparameters:
  n_steps: 128
  batch_size: 1024
  n_epochs: 5
  learning_rate: 1.0e-4
  gamma: 0.99
  gae_lambda: 0.95
  clip_range: 0.1
  ent_coef: 0.0
network: {net_arch: [128, 128], activation: tanh, log_std_init: -1.5}
normalize: {observations: true, rewards: true, clip_obs: 10.0}
total_timesteps: 4000000
seed: 0
torch_threads: 1
evaluation:
  every: 1000000
  churn: train/scenarios/churn_eval.yaml
  validation_seeds: [10000, 10003]
  test_seeds: [20000, 20020]
  scenarios: [thesis/basic_4, thesis/addition, thesis/extraction]
checkpoint: {every: 1000000, keep: 2}
