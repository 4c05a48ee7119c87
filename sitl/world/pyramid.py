"""The world as a texture pyramid: level k has texel ``base * 2**k`` and is centred on the pad.

Each level rasterises the same vector town (see ``shapes``), then gets the same world-fixed colour
variation (low-frequency patches sampled from one noise field in metres) plus texel-scale grain, so
switching level while descending changes sharpness, never the picture. Built once per world config
(several seconds of work, ~20 MB per level), kept in the process and on disk under
``$VTOL_CACHE_DIR/world`` (default ``~/.cache/vtol-landing/world``), keyed by the config and the
generator's source, so a second process loads it in a fraction of a second.
"""

from __future__ import annotations

import contextlib
import hashlib
import logging
import os
import threading
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from sitl.world.config import WorldConfig
from sitl.world.layout import Scene, build_scene
from sitl.world.shapes import LevelFrame, rasterize

CACHE_DIR = Path(os.environ.get("VTOL_CACHE_DIR", Path.home() / ".cache" / "vtol-landing")) / "world"
_CACHE_KEEP = 6  # cached worlds kept on disk (~100 MB each for the shipped config)
_GENERATOR_SOURCES = ("config.py", "layout.py", "pad.py", "shapes.py", "pyramid.py")

log = logging.getLogger(__name__)

_NOISE_TEXEL_M = 1.6  # world-fixed colour variation: patch scale, m
_PATCH_AMPLITUDE = 0.10  # relative albedo variation of the patches
_GRAIN_AMPLITUDE = 0.05  # relative albedo grain at the finest level


@dataclass(frozen=True)
class Level:
    """One pyramid level: where it lies, albedo (BGR uint8), sun shadow and emissive masks (uint8)."""

    frame: LevelFrame
    albedo: np.ndarray
    shadow: np.ndarray
    emissive: np.ndarray


@dataclass(frozen=True)
class LightArrays:
    """All point lights as arrays: ``pos_ned_m`` (L, 3), ``color`` (L, 3) BGR, ``intensity``, ``glare`` (L,)."""

    pos_ned_m: np.ndarray
    color: np.ndarray
    intensity: np.ndarray
    glare: np.ndarray


class World:
    """The ground plane (down = 0 m) around the pad as a texture pyramid plus point lights.

    Use ``World.build(cfg)`` (generate) or ``get_world(cfg)`` (process and disk cache).
    """

    def __init__(self, cfg: WorldConfig, levels: list[Level], lights: LightArrays):
        self.cfg = cfg
        self.levels = levels
        self.lights = lights

    @classmethod
    def build(cls, cfg: WorldConfig) -> World:
        scene = build_scene(cfg)
        builder = _LevelBuilder(cfg, scene)
        levels = [builder.level(k) for k in range(cfg.texture.levels)]
        log.info(
            "world seed %d: %d shapes, %d lights, %d levels",
            cfg.seed,
            len(scene.shapes),
            len(scene.lights),
            len(levels),
        )
        return cls(cfg, levels, _light_arrays(scene))

    def level_frame(self, k: int) -> LevelFrame:
        return level_frame(self.cfg, k)

    @property
    def pad_ned_m(self) -> np.ndarray:
        return np.array([self.cfg.pad.north_m, self.cfg.pad.east_m, 0.0])

    @property
    def pad_corners_ned_m(self) -> np.ndarray:
        """The TLOF square's four corners (4, 3), NED metres: what the truth box encloses."""
        p = self.cfg.pad
        h = p.tlof_size_m / 2
        c, s = np.cos(np.deg2rad(p.heading_deg)), np.sin(np.deg2rad(p.heading_deg))
        local = np.array([[h, h], [h, -h], [-h, -h], [-h, h]])
        ne = local @ np.array([[c, -s], [s, c]]).T + [p.north_m, p.east_m]
        return np.column_stack([ne, np.zeros(4)])

    @property
    def distractor_corners_ned_m(self) -> np.ndarray | None:
        """The rooftop helipad's marked square (4, 3), NED metres, or None where the world has none."""
        d = self.cfg.distractor
        if not (self.cfg.surroundings and d.enabled):
            return None
        h = d.size_m / 2
        return np.array(
            [[d.north_m + a * h, d.east_m + b * h, 0.0] for a, b in ((1, 1), (1, -1), (-1, -1), (-1, 1))]
        )


def level_frame(cfg: WorldConfig, k: int) -> LevelFrame:
    t = cfg.texture
    texel = t.base_texel_m * 2**k
    half = (t.level_size_px - 1) / 2 * texel
    return LevelFrame(cfg.pad.north_m + half, cfg.pad.east_m - half, texel, t.level_size_px)


def _light_arrays(scene: Scene) -> LightArrays:
    ls = scene.lights
    return LightArrays(
        pos_ned_m=np.array([[li.north_m, li.east_m, -li.height_m] for li in ls], dtype=np.float64).reshape(
            -1, 3
        ),
        color=np.array([li.color for li in ls], dtype=np.float32).reshape(-1, 3),
        intensity=np.array([li.intensity for li in ls], dtype=np.float32),
        glare=np.array([li.glare for li in ls], dtype=np.float32),
    )


class _LevelBuilder:
    """Rasterises the scene into levels, with the world-fixed colour variation (one noise field in metres)."""

    def __init__(self, cfg: WorldConfig, scene: Scene):
        self.cfg, self.scene = cfg, scene
        self.half_m = cfg.extent_m + 60.0
        n = int(2 * self.half_m / _NOISE_TEXEL_M)
        rng = np.random.default_rng([cfg.seed, 1])
        field = np.zeros((n, n), np.float32)
        for octave in (3, 10, 30):
            white = rng.standard_normal((n, n)).astype(np.float32)
            field += cv2.GaussianBlur(white, (0, 0), octave, borderType=cv2.BORDER_REFLECT) * octave
        self.field = field / max(float(field.std()), 1e-6)

    def level(self, k: int) -> Level:
        frame = level_frame(self.cfg, k)
        albedo, shadow, emissive = rasterize(self.scene.shapes, frame, self.scene.background_bgr)
        half, field = self.half_m, self.field
        # texel (col, row) -> noise pixel: e = e0 + col*t, n = n0 - row*t; col = (e + half)/nt, row = (half - n)/nt
        nt = 2 * half / field.shape[0]
        t = frame.texel_m
        m = np.array([[t / nt, 0.0, (frame.e0_m + half) / nt], [0.0, t / nt, (half - frame.n0_m) / nt]])
        size = (frame.size_px, frame.size_px)
        flags = cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP
        patches = cv2.warpAffine(field, m, size, flags=flags, borderMode=cv2.BORDER_REFLECT)
        rng = np.random.default_rng([self.cfg.seed, 2, k])
        grain = rng.standard_normal((frame.size_px, frame.size_px), dtype=np.float32)
        gain = 1.0 + _PATCH_AMPLITUDE * patches + (_GRAIN_AMPLITUDE / (1 + k)) * grain
        varied = cv2.multiply(albedo.astype(np.float32), cv2.merge([gain, gain, gain]))
        return Level(frame, cv2.convertScaleAbs(varied), shadow, emissive)


def cache_path(cfg: WorldConfig, cache_dir: Path = CACHE_DIR) -> Path:
    h = hashlib.sha256(cfg.model_dump_json().encode())
    here = Path(__file__).parent
    for name in _GENERATOR_SOURCES:
        h.update((here / name).read_bytes())
    return cache_dir / f"{h.hexdigest()[:24]}.npz"


def save_world(world: World, path: Path) -> None:
    """Write atomically (temporary file, then rename), so concurrent processes never read half a file."""
    arrays = {
        "light_pos": world.lights.pos_ned_m,
        "light_color": world.lights.color,
        "light_intensity": world.lights.intensity,
        "light_glare": world.lights.glare,
    }
    for k, lv in enumerate(world.levels):
        arrays |= {f"albedo{k}": lv.albedo, f"shadow{k}": lv.shadow, f"emissive{k}": lv.emissive}
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(f".{os.getpid()}.tmp")
    with tmp.open("wb") as f:
        np.savez(f, **arrays)
    os.replace(tmp, path)
    _prune(path.parent, keep=_CACHE_KEEP)


def _prune(cache_dir: Path, keep: int) -> None:
    """Delete all but the ``keep`` newest cached worlds (old configs and old generator versions)."""
    dated = []
    for f in cache_dir.glob("*.npz"):
        with contextlib.suppress(OSError):  # another process may be pruning too
            dated.append((f.stat().st_mtime, f))
    for _, old in sorted(dated, reverse=True)[keep:]:
        with contextlib.suppress(OSError):
            old.unlink()


def load_world(cfg: WorldConfig, path: Path) -> World:
    with np.load(path) as z:
        lights = LightArrays(z["light_pos"], z["light_color"], z["light_intensity"], z["light_glare"])
        levels = [
            Level(level_frame(cfg, k), z[f"albedo{k}"], z[f"shadow{k}"], z[f"emissive{k}"])
            for k in range(cfg.texture.levels)
        ]
    return World(cfg, levels, lights)


def _load_or_build(cfg: WorldConfig, use_disk: bool) -> World:
    if not use_disk:
        return World.build(cfg)
    path = cache_path(cfg)
    if path.is_file():
        try:
            return load_world(cfg, path)
        except (OSError, KeyError, ValueError) as exc:
            log.warning("world cache %s unreadable (%s); rebuilding", path, exc)
    world = World.build(cfg)
    try:
        save_world(world, path)
    except OSError as exc:
        log.warning("could not cache the world in %s: %s", path, exc)
    return world


_CACHE: dict[str, World] = {}
_CACHE_LOCK = threading.Lock()


def get_world(cfg: WorldConfig, use_disk_cache: bool = True) -> World:
    """The world for ``cfg``: from this process's cache, else the disk cache, else built (and cached)."""
    key = cfg.model_dump_json()
    with _CACHE_LOCK:
        if key not in _CACHE:
            if len(_CACHE) >= 2:
                _CACHE.pop(next(iter(_CACHE)))
            _CACHE[key] = _load_or_build(cfg, use_disk_cache)
        return _CACHE[key]
