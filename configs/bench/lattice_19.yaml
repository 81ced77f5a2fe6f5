# Probes scale: a full hexagon of 19 robots (two rings around one), jittered.
name: lattice_19
description: Nineteen robots settle from a lattice jittered by up to 0.05 m.
world: {max_time: 40.0}
agents:
  lattice: {n: 19, jitter: 0.05}
