# Lab variant of extraction (thesis Section 7, Fig. 27): the same scenario with a LIDAR noise model
# plausible for an RPLidar A1 in a lab. Numbers and sources:
# - noise_rel 0.01: Slamtec's RPLidar A1 datasheet gives a ranging accuracy of 1% of the
#   distance up to 3 m (2% to 5 m); taken here as the 1-sigma proportional noise.
# - noise_std 0.002 m: residual absolute noise (the datasheet's resolution is < 0.5 mm below
#   1.5 m, so this is a conservative floor for vibration and mast-surface effects).
# - dropout 0.02: a thin 5 cm mast returns weakly at grazing rays; 2% lost returns.
# - bearing_std 0.0035 rad (0.2 deg): motor speed jitter of a 5.5 Hz, 360-sample scan.
# - resolution 0: the thesis's "0.2 m resolution" is its own reading of the datasheet, not
#   the sensor's; quantisation stays off (set lidar.resolution to try it).
# The thesis reports (lab): converges, less smoothly than in simulation; jumps in the error.
name: extraction_lab
description: (lab LIDAR noise) Four robots settle, then one is driven out faster than its neighbours can follow.
reproduces: "Fig. 27 (Section 7, lab): converges, less smoothly; jumps in the error"
seed: 0
world: {max_time: 60.0}
lidar: {noise_rel: 0.01, noise_std: 0.002, dropout: 0.02, bearing_std: 0.0035}
formation: {distance: 0.8, neighbor_range: 1.2}
agents:
  - {name: nexus_1, position: [-0.46, -0.17]}
  - {name: nexus_2, position: [-0.15, 0.65]}
  - {name: nexus_3, position: [0.47, 0.16]}
  - {name: nexus_4, position: [0.12, -0.67]}
events:
  - {type: exit, time: 30.0, name: nexus_2, speed: 0.4, timeout: 30.0}
policy: {name: thesis, learner: nexus_2}  # --policy MODEL@learner+thesis: the model drives nexus_2
