"""The physical world: specs, pymunk bodies, placement geometry, lattices, the sensing graph.

======================  =====================================================================
module                  contents
======================  =====================================================================
``sim.specs``           pydantic specs of robots, LIDAR, arena and obstacles (units in fields)
``sim.world``           :class:`World`: holonomic robots in a pymunk space, contacts, commands
``sim.clock``           simulated time from step counts, on the control grid (no float drift)
``sim.geometry``        distances to obstacles, whether a robot's disc fits (placement)
``sim.lattice``         compact triangular-lattice patches and free boundary slots
``sim.spatial``         grid neighbour search: pairs of points within a reach
``sim.graph``           the true sensing graph and its edge errors
``sim.truth``           per-step ground-truth infos, materialised on first read
``sim.batch``           many worlds at once: commands, steps, positions, contacts
``sim.ids``             robot ids ``nexus_k`` and their labels
``sim.compiled``        optional numba compilation shared by the compiled kernels
======================  =====================================================================

The bottom layer: it imports numpy, pymunk and pydantic, and nothing else of the package.
"""
