"""The simulated robot of the paper's Sec. V and the episode loop.

* ``config``: ``SimConfig`` and its parts (odometry noise, detector, laser, battery, navigation, loop
  closures).
* ``navigation``: random navigation tasks and shortest collision-free paths, cached per map.
* ``motion``: odometry = true motion plus noise growing with translation and rotation.
* ``sensors`` / ``raycast``: the range-bearing detector (circular field of view, no sight through walls)
  and the laser scan, on exact vectorised grid ray casting.
* ``episode``: ``EpisodeConfig``, ``run_episode`` and its inverted-control form ``episode_steps``
  (documented semantics: decision cadence, state, seeds, failures).
* ``loop_closures``: simulated place recognition and its perceptual aliasing (beyond the paper).
* ``consistency``: the NEES of the SLAM's pose covariance along an episode (is it honest?).
* ``replay_deployment``: markers deployed along a recorded data set's run (Victoria Park, Sec. V-E).
* ``interfaces``: ``DecisionState``, ``EpisodeInfo``, ``Policy``, ``EpisodeResult``.

This package's ``__init__`` imports nothing, so that ``lmslam.sim.interfaces`` (which every policy
imports) stays free of gtsam; import ``lmslam.sim.episode`` for the loop.
"""
