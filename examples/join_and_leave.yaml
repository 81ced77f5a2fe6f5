# A scenario of your own: five robots settle on a hexagon's half, a sixth appears 2 m out and is
# driven in until its scan sees two robots (then the thesis controller takes over), and later
# a boundary robot drives out of the formation. examples/own_scenario.py runs it.
name: join_and_leave
description: Five robots; one joins from 2 m out at t = 8 s, one leaves at t = 22 s.
world:
  max_time: 36.0
agents:
  lattice: {n: 5, jitter: 0.03}
events:
  - type: spawn
    time: 8.0
    name: nexus_6
    position: [-0.6, 2.2]
    approach: {speed: 0.3, toward: null}
  - {type: exit, time: 22.0, name: nexus_3, speed: 0.4, timeout: 12.0}
