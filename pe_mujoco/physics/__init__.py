"""The MuJoCo arena (DESIGN §5), one module per job.

``config`` (every constant, validated), ``arena`` (assembly from ``assets/`` with
``MjSpec``), ``controller`` (cell-snapping targets, substep schedule, mocap glide),
``discretise`` (the ``snap_margin`` layer), ``reserve_mode`` / ``physics_mode`` (the two
conflict modes), ``diffdrive`` (the wheeled robots' controller and schedule),
``robot_realism`` (per-episode dynamics of robots), ``backend`` (``MujocoBackend``, backend
``"mujoco"``), ``render`` (off-screen frames and overlays). Nothing is imported here, so
``import pe_mujoco`` does not load MuJoCo.
"""
