# PPO on the leave task (configs/train/tasks/leave.yaml): the learner stands on the
# boundary of a settled formation and must get out of everyone's range without contact;
# the comparisons are the thesis controller and the scripted exit.
#
# Budget: one core, n_envs 1. Measured on a loaded 2-core VM (train.py, 20k steps of this
# config pinned to one core): the env steps at ~860 steps/s, PPO's forward passes cost
# ~0.65 ms a step and an update ~0.3 s a rollout, i.e. ~500 samples/s, so 1.2M steps plus
# 24 evaluations take ~40 min (~30 min on an idle core); eval.json reports the split.
# The reward weights and the budget are for tuning (task_overrides, or the task file).
name: leave
description: PPO, 0.8M steps, [128, 128] tanh, VecNormalize; vs the thesis controller and scripted exit.
task: leave
task_overrides:
  - observation.encoding=objects   # the 6 nearest objects of the scan, not 360 raw readings
algorithm: ppo
hyperparameters:
  n_steps: 2048          # env steps per rollout (per env)
  batch_size: 256        # minibatch of the updates
  n_epochs: 10           # passes over each rollout
  learning_rate: 3.0e-4
  gamma: 0.99            # discount per 0.1 s step: a 10 s horizon
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.0
network: {net_arch: [128, 128], activation: tanh, log_std_init: -1.0}   # initial spread 0.22 m/s
n_envs: 1
vec_env: auto            # subprocess workers when n_envs > 1
normalize: {observations: true, rewards: true, clip_obs: 10.0}
total_timesteps: 800000
seed: 0
torch_threads: 1         # one thread is fastest for a [128, 128] network
evaluation:
  every: 25000                     # 24 learning-curve rows
  validation_seeds: [10000, 10010] # during training
  test_seeds: [20000, 20050]       # final report only (eval.json): 50 held-out episodes
checkpoint: {every: 100000, keep: 3}
