"""REACH: 3D hand pose estimation from cameras at the corners of a room."""

__version__ = "0.1.0"
