# Probes scale: three rings (37 robots); errors must not pile up across the formation.
name: lattice_37
description: Thirty-seven robots settle from a lattice jittered by up to 0.05 m.
world: {max_time: 40.0}
agents:
  lattice: {n: 37, jitter: 0.05}
