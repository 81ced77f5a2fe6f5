"""The simulated LIDAR: closed-form ray casting, the sensor model, reading a scan.

========================  ===================================================================
module                    contents
========================  ===================================================================
``sensors.lidar``         :class:`Lidar`: world scans (numpy or compiled kernel, one world or
                          many, one thread or all cores) + sensor noise
``sensors.lidar_kernel``  the compiled (numba) kernel behind ``Lidar(backend="numba")``
``sensors.scan``          ray bearings, hit clusters, counting and locating the objects seen
========================  ===================================================================

Imports :mod:`formation_env.sim` only.
"""
