"""World configuration (``configs/world.yaml``): the town around the vertiport, its pad and its texture pyramid.

Every length is in metres in local NED (north, east); the ground plane is at down = 0 m.
"""

from __future__ import annotations

from pathlib import Path

from pydantic import Field

from msgs.config import FrozenConfig, load_config

REPO_ROOT = Path(__file__).resolve().parents[2]
DEFAULT_WORLD_CONFIG = REPO_ROOT / "configs" / "world.yaml"


class PadConfig(FrozenConfig):
    """The target vertiport pad: a square touchdown and lift-off area (TLOF) inside a safety apron."""

    north_m: float = Field(0.0, ge=-200.0, le=200.0, description="pad centre north of home, m")
    east_m: float = Field(0.0, ge=-200.0, le=200.0, description="pad centre east of home, m")
    heading_deg: float = Field(0.0, ge=-180.0, le=180.0, description="rotation of the markings, deg")
    tlof_size_m: float = Field(20.0, ge=4.0, le=40.0, description="side of the touchdown square, m")
    apron_size_m: float = Field(34.0, ge=6.0, le=60.0, description="side of the concrete apron, m")
    perimeter_lights: int = Field(24, ge=0, le=96, description="number of TLOF edge lights")
    floodlights: int = Field(4, ge=0, le=12, description="floodlight poles around the apron")


class DistractorConfig(FrozenConfig):
    """A second, pad-like marking (a rooftop helipad) that a detector may confuse with the target."""

    enabled: bool = Field(True, description="draw the distractor pad")
    north_m: float = Field(-70.0, ge=-400.0, le=400.0, description="distractor centre north, m")
    east_m: float = Field(85.0, ge=-400.0, le=400.0, description="distractor centre east, m")
    size_m: float = Field(15.0, ge=4.0, le=30.0, description="side of the distractor roof marking, m")


class TextureConfig(FrozenConfig):
    """The multi-resolution ground texture: level k has texel ``base * 2**k`` and covers ``size_px`` texels."""

    base_texel_m: float = Field(0.025, ge=0.005, le=0.5, description="texel size of the finest level, m")
    level_size_px: int = Field(2048, ge=256, le=8192, description="side of every level, texels")
    levels: int = Field(5, ge=1, le=8, description="number of levels (each doubles the texel size)")


class WorldConfig(FrozenConfig):
    """The town: a seeded street grid of blocks (buildings, parking lots, parks) around the vertiport."""

    seed: int = Field(7, ge=0, description="layout seed: the town is fixed for a project, like a real one")
    extent_m: float = Field(420.0, ge=50.0, le=2000.0, description="half side of the generated town, m")
    block_size_m: tuple[float, float] = Field((70.0, 120.0), description="min, max block side, m")
    road_width_m: float = Field(14.0, ge=4.0, le=40.0, description="carriageway width, m")
    sidewalk_m: float = Field(3.0, ge=0.0, le=10.0, description="sidewalk width each side, m")
    street_light_spacing_m: float = Field(30.0, ge=5.0, le=200.0, description="street lamp spacing, m")
    building_fraction: float = Field(0.55, ge=0.0, le=1.0, description="share of blocks with buildings")
    parking_fraction: float = Field(0.25, ge=0.0, le=1.0, description="share of blocks with parking")
    sun_azimuth_deg: float = Field(
        140.0, ge=0.0, le=360.0, description="sun bearing for shadows, deg from north"
    )
    sun_elevation_deg: float = Field(
        48.0, ge=5.0, le=90.0, description="sun elevation for shadow length, deg"
    )
    surroundings: bool = Field(True, description="False: the pad alone on plain ground (geometry tests)")
    pad: PadConfig = PadConfig()
    distractor: DistractorConfig = DistractorConfig()
    texture: TextureConfig = TextureConfig()


def load_world_config(path: str | Path | None = None, overrides: dict | None = None) -> WorldConfig:
    """Load ``configs/world.yaml`` (or ``path``), with dotted ``overrides`` such as ``{"pad.north_m": 5}``."""
    return load_config(WorldConfig, DEFAULT_WORLD_CONFIG if path is None else path, overrides)
