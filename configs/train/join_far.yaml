# PPO on the join_far task (configs/train/tasks/join_far.yaml): the learner starts 2-5 m
# from a settled formation, outside sensing range, and must find it and join (the thesis
# controller does not move from there: its success rate is 0).
#
# Budget: one core, n_envs 1 (episodes up to 30 s: 300 steps). Measured on a loaded 2-core
# VM (train.py, 20k steps of join_near pinned to one core): the env steps at ~860 steps/s,
# PPO's forward passes cost ~0.65 ms a step and an update ~0.3 s a rollout, i.e. ~500
# samples/s, so 1.2M steps plus 24 evaluations take ~40 min (~30 min on an idle core);
# eval.json reports the split. The reward weights and the budget are for tuning
# (task_overrides, or the task file).
name: join_far
description: PPO, 1M steps, [128, 128] tanh, VecNormalize; compared with the thesis controller.
task: join_far
task_overrides:
  - observation.encoding=objects   # the 6 nearest objects of the scan, not 360 raw readings
  # "calm" weights: with the task's defaults the learner rammed the formation (collisions in
  # 40 % of validation episodes after 480k steps, peak displacement 0.6-0.7 m)
  - reward.displacement=200
  - reward.edge_peak=50
  - reward.collision=5
  - reward.error=1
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
total_timesteps: 1000000
seed: 0
torch_threads: 1         # one thread is fastest for a [128, 128] network
evaluation:
  every: 50000                     # 24 learning-curve rows
  validation_seeds: [10000, 10010] # during training
  test_seeds: [20000, 20050]       # final report only (eval.json): 50 held-out episodes
checkpoint: {every: 100000, keep: 3}
