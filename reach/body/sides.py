"""Left and right from the room views alone (``tokens.sides: room``): which views' COCO labels
to trade so that every view names the person's left hand alike, with no chest camera to say which
side is which (REACH-Net's inputs at test time). ``reach triangulate`` makes the views agree the
same way (:func:`reach.geometry.robust_triangulation.mirrored_views`) and lets the worn chest
cameras tell the two labellings apart (:func:`reach.annotate.triangulate.chest_left`)."""

from __future__ import annotations

import numpy as np

from reach.body.coco import MIRROR, facing_left, left_axis
from reach.geometry.robust_triangulation import mirror_views, mirrored_views, triangulate_robust

#: weights of :func:`room_sides`' evidence: the head's facing, the views' own labels, and the
#: skeleton's left staying where it was a frame before (cosines and a vote share, each in [-1, 1];
#: chosen on the training subjects: `docs/findings.md`)
FACING_WEIGHT, VOTE_WEIGHT, CONTINUITY_WEIGHT = 1.0, 0.2, 4.0


def room_sides(
    origins: np.ndarray, dirs: np.ndarray, weights: np.ndarray, up: np.ndarray, *, tau_m: float
) -> np.ndarray:
    """Which views' left and right labels to trade, per frame, from the room views alone.

    What REACH-Net's inputs need at test time, where no chest camera is worn: the views are made
    to agree (:func:`reach.geometry.robust_triangulation.mirrored_views`), and which of the two
    labellings left is the person's is decided over the whole sequence at once (a two-state
    Viterbi path) from

    * the facing of the head: the agreed skeleton, triangulated, turns its :func:`left_axis`
      towards :func:`facing_left` (midline points only, the same under either labelling);
    * the views' vote: a labelling that keeps more views' detected labels is likelier (the body
      model mirrors a view seen from the front, not every view);
    * continuity: between consecutive frames a person's left does not flip.

    Args:
        origins, dirs: ``(Q, 17, C, 3)`` world rays of the COCO keypoints of C views, Q
            consecutive frames [m].
        weights: ``(Q, 17, C)`` view weights; 0 or NaN = missing.
        up: ``(3,)`` the world's up direction.
        tau_m: [m] the agreement radius (:func:`triangulate_robust`).
    Returns:
        ``(Q, C)`` bool.
    """
    Q, K, C = np.shape(weights)
    mirrored = mirrored_views(origins, dirs, weights, MIRROR, tau_m=tau_m)
    O, D, W = mirror_views(origins, dirs, weights, mirrored, MIRROR)
    res = triangulate_robust(
        O.reshape(Q * K, C, 3), D.reshape(Q * K, C, 3), W.reshape(Q * K, C), tau_m=tau_m, accept_m=tau_m, min_views=2
    )
    joints = np.where(res.ok[:, None], res.points, np.nan).reshape(Q, K, 3)
    left = left_axis(joints)

    def cosine(a: np.ndarray, b: np.ndarray) -> np.ndarray:
        with np.errstate(invalid="ignore", divide="ignore"):
            cos = np.sum(a * b, 1) / (np.linalg.norm(a, axis=1) * np.linalg.norm(b, axis=1))
        return np.nan_to_num(cos, nan=0.0)

    present = (np.nan_to_num(W) > 0).any(1)  # (Q, C) the view sees the person
    vote = np.sum(present & ~mirrored, 1) - np.sum(present & mirrored, 1)
    evidence = FACING_WEIGHT * cosine(left, facing_left(joints, up)) + VOTE_WEIGHT * vote / np.maximum(
        present.sum(1), 1
    )  # (Q,) for the agreed labelling, against for its mirror
    keep = CONTINUITY_WEIGHT * cosine(left[1:], left[:-1])  # (Q - 1,) for the same state in a row
    # Viterbi over state 0 = the agreed labelling, 1 = its mirror
    score = np.array([evidence[0], -evidence[0]]) if Q else np.zeros(2)
    back = np.zeros((Q, 2), np.int64)
    for t in range(1, Q):
        trans = np.array([[keep[t - 1], -keep[t - 1]], [-keep[t - 1], keep[t - 1]]])  # [from, to]
        total = score[:, None] + trans
        back[t] = total.argmax(0)
        score = total.max(0) + np.array([evidence[t], -evidence[t]])
    state = np.zeros(Q, np.int64)
    if Q:
        state[-1] = int(score.argmax())
        for t in range(Q - 1, 0, -1):
            state[t - 1] = back[t, state[t]]
    out: np.ndarray = mirrored ^ (state == 1)[:, None]
    return out
