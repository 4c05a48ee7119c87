"""The simulated world under the camera: a seeded town around a vertiport pad, as a lit texture pyramid."""

from sitl.world.config import DEFAULT_WORLD_CONFIG, WorldConfig, load_world_config
from sitl.world.lighting import Illumination, LitPyramid, light_world
from sitl.world.pyramid import Level, LightArrays, World, get_world

__all__ = [
    "DEFAULT_WORLD_CONFIG",
    "Illumination",
    "Level",
    "LightArrays",
    "LitPyramid",
    "World",
    "WorldConfig",
    "get_world",
    "light_world",
    "load_world_config",
]
