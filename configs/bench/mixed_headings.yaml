# Probes the common reference frame (a thesis future-work item): every robot's frame points
# another way, so the same body-frame command moves each robot in a different world direction.
name: mixed_headings
description: Four robots with headings 0, 90, 200 and 300 degrees settle.
world: {max_time: 40.0}
agents:
  - {name: nexus_1, position: [-0.46, -0.17], heading: 0.0}
  - {name: nexus_2, position: [-0.15, 0.65], heading: 1.5708}
  - {name: nexus_3, position: [0.47, 0.16], heading: 3.4907}
  - {name: nexus_4, position: [0.12, -0.67], heading: 5.2360}
