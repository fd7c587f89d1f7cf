"""``reach check-capture``: validate takes as the stages will read them
(:func:`reach.io.capture.check_capture_for_stages`)."""

from __future__ import annotations

PARAMS = ("triangulate.min_views",)
