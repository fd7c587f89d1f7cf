"""Scripted daily activities of the synthetic twin and the take simulator.

A take is a sequence of activities (:data:`ACTIVITIES`), each a sequence of *phases* with
durations (scaled by the subject's tempo and jittered). Each phase says where the body root
goes (walking along planned paths between furniture, turning, standing), which posture it
blends to (stand, bend to reach low, sit, kneel), where each hand goes (relaxed at the side,
carried relative to the body, at a furniture target, along a scripted path such as wiping
circles or a swinging fridge door, or on an object held by the other hand), which grasp each
hand forms and when (:mod:`reach.synth.grasps`), whether it touches something, and what the
objects do (rest, scripted motion, attached to a hand). Arms are solved by analytic IK with
minimum-jerk blending between successive hand targets, so that hand articulation is coupled to
the body motion and to the activity phase. Approach phases pre-shape the hand ('open'), contact
phases close the task's grasp (each person's own variant of it), release phases free the hand:
a free hand moves through gestures and idle keyposes (:mod:`~reach.synth.activities.gestures`)
chosen by the person's tastes and by what the body does (walking, standing, sitting). Where a grasp leaves freedom (palm on a
plane, fingers round a cylinder or an edge), the hand is turned about that free axis so that
the fingers follow the forearm (a near-neutral wrist); a last clamp keeps the wrist within
75 deg of the forearm.

Everything is expressed in the world frame of :mod:`reach.synth.rooms` (metres, z up). Hand
orientation: ``global_orient`` is the world rotation of MANO's canonical hand frame of that side
(see :mod:`reach.synth.grasps`), ``hand_pose`` is MANO's flat-hand-mean articulation.

The package, by responsibility:

* :mod:`~reach.synth.activities.transforms` — minimum-jerk profiles, homogeneous transforms,
  rotation helpers.
* :mod:`~reach.synth.activities.planner` — :class:`PathPlanner`, walking paths around furniture.
* :mod:`~reach.synth.activities.builder` — hand/object specs, phases and the phase builder the
  scripts drive.
* :mod:`~reach.synth.activities.scripts` — the activity scripts and their phases
  (:data:`ACTIVITIES`).
* :mod:`~reach.synth.activities.gestures` — :class:`FreeHand`, the finger motion of a free hand.
* :mod:`~reach.synth.activities.simulate` — phases to per-frame states, :func:`simulate_take`.
* :mod:`~reach.synth.activities.tracks` — the outputs: :class:`TakeMotion`, :class:`HandTrack`,
  :class:`ObjectTrack`.
"""

from reach.synth.activities.planner import PathPlanner
from reach.synth.activities.scripts import ACTIVITIES
from reach.synth.activities.simulate import simulate_take
from reach.synth.activities.tracks import HandTrack, ObjectTrack, TakeMotion
from reach.synth.activities.transforms import min_jerk

__all__ = [
    "ACTIVITIES",
    "HandTrack",
    "ObjectTrack",
    "TakeMotion",
    "simulate_take",
    "min_jerk",
    "PathPlanner",
]
