"""Synthetic twin of the REACH capture: rooms, people, activities and grasps.

* :mod:`reach.synth.rooms` — furnished rooms with ceiling ArUco markers and 16 camera mounts.
* :mod:`reach.synth.people` — subjects (body and hand size, build, appearance).
* :mod:`reach.synth.skeleton` — the parametric body skeleton: FK, limb IK, postures, body
  geometry and the chest-camera mount.
* :mod:`reach.synth.grasps` — MANO-style grasp library and the hand-frame convention.
* :mod:`reach.synth.activities` — scripted daily activities and
  :func:`~reach.synth.activities.simulate_take` (a package, one module per responsibility).
"""
