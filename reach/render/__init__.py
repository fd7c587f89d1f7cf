"""Ray-casting renderer of analytic scenes (rooms, furniture, people, hands, markers).

Works on world-frame rays from any exact camera model; see :mod:`reach.render.raycast`.
"""

from .post import add_sensor_noise, blend_subframes, downsample, supersample_pixels, to_uint8_bgr, vignette
from .raycast import (
    Hits,
    RenderResult,
    StaticLayer,
    render,
    render_dynamic,
    render_dynamic_hits,
    render_static,
    z_depth,
)
from .scene import (
    Boxes,
    Capsules,
    DirectionalLight,
    Ellipsoids,
    Label,
    PointLight,
    Quads,
    Scene,
    Spheres,
    Triangles,
    mesh_triangles,
)
from .textures import Checker, ImageTexture, Texture, Tiles, ValueNoise, Wood, aruco_marker_texture, poster_texture

__all__ = [
    "Boxes",
    "Capsules",
    "Checker",
    "DirectionalLight",
    "Ellipsoids",
    "ImageTexture",
    "Label",
    "PointLight",
    "Quads",
    "Hits",
    "RenderResult",
    "Scene",
    "Spheres",
    "StaticLayer",
    "Texture",
    "Tiles",
    "Triangles",
    "ValueNoise",
    "Wood",
    "add_sensor_noise",
    "aruco_marker_texture",
    "mesh_triangles",
    "blend_subframes",
    "downsample",
    "poster_texture",
    "render",
    "render_dynamic",
    "render_dynamic_hits",
    "render_static",
    "supersample_pixels",
    "to_uint8_bgr",
    "vignette",
    "z_depth",
]
