"""Which hand model a set of MANO parameters is posed with, from the annotation to the evaluation.

The annotation's θ and β come from the ``hand_regressor`` backend, and every later stage (the
fusion across chest views, the annotation's accuracy, REACH-Net's and the baselines' losses, the
evaluation, ``reach infer``) poses them with the same model: θ and the global orientation share
MANO's kinematic tree and flat-hand convention in both models, β does not share a basis.

- the built-in reach-hand (:func:`reach.body.hand_mesh.build_reach_hand`, ``mano_dir`` None),
  sized to a subject's measured hand (``subject.json``'s ``hand_length_m`` / ``hand_width_m``)
  where the stage knows the subject, else to the twin's default hand (0.18 × 0.085 m): the
  pretrained ``reach`` regressor's β are in its basis;
- MANO from ``mano_dir/MANO_{LEFT,RIGHT}.pkl`` (:func:`reach.body.mano.load_mano`, fingertips in
  smplx's convention, as HaMeR's MANO layer and ARCTIC use them; β carries the hand's size, so a
  subject's measurements are not used): HaMeR predicts MANO's parameters.

:func:`labels_hand_model` says which one the params' ``hand_regressor`` implies.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import torch

from reach.body.hand import HandLayer, HandModelData
from reach.body.hand_mesh import build_reach_hand
from reach.io.errors import CaptureError, FileFieldError

__all__ = ["DEFAULT_HAND_SIZE", "HAND_MODEL_PARAMS", "HandModel", "MANO_REGRESSORS", "labels_hand_model"]

#: the twin's default hand, (length, width) m: wrist joint to middle fingertip, palm width
DEFAULT_HAND_SIZE = (0.18, 0.085)

#: ``hand_regressor`` backends whose θ/β are MANO's → the directory below ``perception.external``
#: holding ``MANO_LEFT.pkl`` and ``MANO_RIGHT.pkl`` (the backend's own weight directory)
MANO_REGRESSORS = {"hamer": "hamer"}

SIDES = ("left", "right")


@dataclass(frozen=True)
class HandModel:
    """The hand model θ/β are posed with: MANO from ``mano_dir`` (its ``MANO_LEFT.pkl`` and
    ``MANO_RIGHT.pkl``), or the built-in reach-hand when ``mano_dir`` is None. Hashable (a cache key)."""

    mano_dir: Path | None = None

    @property
    def name(self) -> str:
        """``"mano"`` or ``"reach"``."""
        return "reach" if self.mano_dir is None else "mano"

    @property
    def sized_by_subject(self) -> bool:
        """Whether a subject's measured hand sizes the model (the reach-hand; its β0, the overall
        size, is then set to 0 by the annotation) rather than β (MANO)."""
        return self.mano_dir is None

    def data(self, side: str, hand_size: tuple[float, float] | None = None) -> HandModelData:
        """The model of ``side`` (``"left"`` / ``"right"``); ``hand_size`` ``(length, width)`` m
        sizes the reach-hand (None: :data:`DEFAULT_HAND_SIZE`) and is ignored for MANO.

        Raises:
            CaptureError: a MANO file is missing or malformed (naming it).
        """
        if self.mano_dir is None:
            return build_reach_hand(side, *(hand_size or DEFAULT_HAND_SIZE))
        from reach.body.mano import load_mano

        path = Path(self.mano_dir) / f"MANO_{side.upper()}.pkl"
        if not path.is_file():
            raise CaptureError(path, "MANO model file missing")
        try:
            return load_mano(path, side=side, tips="smplx")
        except FileFieldError as err:
            raise CaptureError(err.path, err.detail, err.field) from None

    def models(self, hand_size: tuple[float, float] | None = None) -> dict[str, HandModelData]:
        """:meth:`data` of both sides, keyed ``"left"`` / ``"right"``."""
        return {s: self.data(s, hand_size) for s in SIDES}

    def layers(
        self, hand_size: tuple[float, float] | None = None, *, dtype: torch.dtype = torch.float32
    ) -> dict[str, HandLayer]:
        """Flat-hand-mean :class:`HandLayer` of both sides, keyed ``"left"`` / ``"right"``."""
        return {s: HandLayer(d, flat_hand_mean=True, dtype=dtype) for s, d in self.models(hand_size).items()}


#: the params :func:`labels_hand_model` reads (a stage that calls it declares them)
HAND_MODEL_PARAMS = ("perception.hand_regressor", "perception.external")


def labels_hand_model(perception) -> HandModel:
    """The hand model of the θ/β that the params' ``hand_regressor`` backend predicts, and so of
    the annotation and of every model trained on it (``perception``: the params'
    :class:`reach.params.PerceptionParams`): MANO from the backend's weight directory below
    ``perception.external`` for HaMeR, else the built-in reach-hand."""
    sub = MANO_REGRESSORS.get(perception.hand_regressor)
    return HandModel(None if sub is None else Path(perception.external) / sub)
