"""The simulated LIDAR: closed-form ray casting, the sensor model, scan helpers.

======================  =====================================================================
module                  contents
======================  =====================================================================
``sensors.lidar``       :class:`Lidar`: world scan (numpy or compiled kernel) + sensor noise
``sensors.lidar_kernel`` the compiled (numba) kernel behind ``Lidar(backend="numba")``
======================  =====================================================================

Imports :mod:`formation_env.sim` only.
"""
