# Probes mismatched desired distances (nexus_4 wants 1.0 m, the others 0.9 m) without the mismatch estimator: the formation drifts.
name: mismatch_estimator_off
description: Mismatched desired distances, thesis controller without the estimator.
world: {max_time: 90.0}
formation: {distance: 0.9, neighbor_range: 1.2}
agents:
  - {name: nexus_1, position: [-0.51, -0.19]}
  - {name: nexus_2, position: [-0.17, 0.73]}
  - {name: nexus_3, position: [0.52, 0.18]}
  - {name: nexus_4, position: [0.14, -0.75], distance: 1.0}
policy: {name: thesis}
