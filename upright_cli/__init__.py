"""upright: balance objects on a mobile manipulator's tray while it moves (the waiter's problem).

Naming scheme (docs/design.md §Conventions), used throughout the package:

- ``r_ab_c``: position of point/frame ``a`` relative to ``b``, expressed in frame ``c``
  (``r_ew_w``: end effector relative to world, in world).
- ``C_ab``: rotation matrix taking frame-``b`` vectors to frame ``a`` (``C_we`` maps e to w).
- A trailing ``_e``/``_w`` on a vector names the frame it is expressed in
  (``omega_e``: EE angular velocity in e; ``g_e``: gravity in e).
- Frames: ``w`` world (z up), ``b`` mobile base, ``e`` end effector = centre of the tray's top
  surface (z normal to the tray), ``o`` an object's CoM frame (axes parallel to the object's).

Units are SI (m, s, kg, rad, N); quaternions are stored ``[x, y, z, w]``.
"""

__version__ = "0.1.0"
