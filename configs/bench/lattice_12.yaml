# Probes scale: twelve robots, more than the thesis ever ran, from a jittered lattice.
name: lattice_12
description: Twelve robots settle from a lattice jittered by up to 0.05 m.
world: {max_time: 40.0}
agents:
  lattice: {n: 12, jitter: 0.05}
