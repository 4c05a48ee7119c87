"""The downward camera: exact ground-plane rendering from the vehicle pose, then light, weather and sensor.

Per frame: pick the pyramid level whose texel is just finer than the image footprint, warp it into
the image with the ground homography (one ``cv2.warpPerspective``: the geometry is exact for the
ground plane), decode to radiance, meter and expose, then fog, lamps, motion blur, rain, lens drops,
vignetting, glare and noise. Everything that does not depend on the pose is precomputed per world and
per condition. Thread-safe: ``render`` reads one immutable snapshot; ``set_condition`` swaps it.
"""

from __future__ import annotations

import logging
import threading
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from msgs.camera import CameraHeader
from sitl.camera import effects as fx
from sitl.camera.config import CameraConfig, Condition, ConditionConfig, load_camera_config, load_condition
from sitl.camera.geometry import CameraPose, Pinhole, polygon_box, quat_to_rot, rodrigues, warp_matrix
from sitl.world import Illumination, LitPyramid, World, get_world, light_world, load_world_config

log = logging.getLogger(__name__)

_FOG_GRID_PX = 8  # fog transmittance is smooth: computed every 8 px and interpolated
_MIN_LIGHT_DIST_M = 0.5


@dataclass(frozen=True)
class RenderedFrame:
    """One camera image (BGR uint8), the true pad box in it (x0, y0, x1, y1 px, or None), intrinsics."""

    image_bgr: np.ndarray
    pad_box_px: tuple[float, float, float, float] | None
    fx: float
    fy: float
    cx: float
    cy: float
    exposure_s: float = 0.0
    gain: float = 1.0


@dataclass(frozen=True)
class _ConditionState:
    name: str
    seed: int
    cfg: ConditionConfig
    lit: LitPyramid
    banks: fx.Banks


def _illumination(c: ConditionConfig) -> Illumination:
    li = c.lighting
    return Illumination(li.sun, li.sun_bgr, li.sky, li.sky_bgr, li.lamps, li.glow, li.wet_albedo)


class Camera:
    """Renders what the belly camera sees; see ``from_config``."""

    def __init__(
        self,
        cfg: CameraConfig,
        world: World,
        condition: str | Condition = Condition.DAY,
        seed: int = 0,
        conditions_dir: Path | None = None,
    ):
        self.cfg = cfg
        self.world = world
        self.pinhole = Pinhole.from_fov(cfg.width_px, cfg.height_px, cfg.fov_h_deg)
        self._conditions_dir = conditions_dir
        self._fog_rays = self.pinhole.unit_rays(_FOG_GRID_PX)
        self._vignette = fx.vignette_map(cfg.height_px, cfg.width_px, cfg.sensor.vignetting)
        self._lit_cache: dict[str, LitPyramid] = {}
        self._lock = threading.Lock()
        self._state: _ConditionState | None = None
        self.set_condition(condition, seed)

    @classmethod
    def from_config(
        cls,
        camera_cfg_path: str | Path | None = None,
        world_cfg_path: str | Path | None = None,
        condition: str | Condition = Condition.DAY,
        seed: int = 0,
        camera_overrides: dict | None = None,
        world_overrides: dict | None = None,
    ) -> Camera:
        """Camera from ``configs/camera.yaml`` and the world from ``configs/world.yaml`` (cached per process)."""
        cfg = load_camera_config(camera_cfg_path, camera_overrides)
        world = get_world(load_world_config(world_cfg_path, world_overrides))
        return cls(cfg, world, condition, seed)

    @property
    def rate_hz(self) -> float:
        return self.cfg.rate_hz

    @property
    def condition(self) -> str:
        assert self._state is not None
        return self._state.name

    @property
    def pad_ned_m(self) -> np.ndarray:
        return self.world.pad_ned_m

    def set_condition(self, name: str | Condition, seed: int = 0) -> None:
        """Switch lighting and weather (and the noise seed); relighting the world takes about a second."""
        if int(seed) < 0:
            raise ValueError(f"seed must be >= 0, got {seed}")
        name = str(name)
        cond = load_condition(name, self._conditions_dir)
        with self._lock:
            lit = self._lit_cache.get(name)
            if lit is None:
                lit = light_world(self.world, _illumination(cond))
                self._lit_cache = {name: lit, **dict(list(self._lit_cache.items())[:1])}
            banks = fx.make_banks(cond, self.cfg.height_px, self.cfg.width_px, int(seed))
            self._state = _ConditionState(name, int(seed), cond, lit, banks)
        log.info("camera condition %s, seed %d", name, seed)

    def pose(self, pos_ned_m, quat_wxyz) -> CameraPose:
        return CameraPose.of_vehicle(
            _vec(pos_ned_m, 3, "pos_ned_m"), quat_to_rot(quat_wxyz, "quat_wxyz"), self.cfg.mount_body_m
        )

    def pad_box(self, pos_ned_m, quat_wxyz) -> tuple[float, float, float, float] | None:
        """The true box of the touchdown square in the image at this pose (None when out of view)."""
        return polygon_box(self.pinhole, self.pose(pos_ned_m, quat_wxyz), self.world.pad_corners_ned_m)

    def render(self, pos_ned_m, quat_wxyz, vel_ned_m_s, omega_body_rad_s, t_s: float) -> RenderedFrame:
        """The frame at sim time ``t_s`` seen from this vehicle state (NED m, m/s; body rad/s)."""
        st = self._state
        assert st is not None
        r_nb = quat_to_rot(quat_wxyz, "quat_wxyz")
        pos = _vec(pos_ned_m, 3, "pos_ned_m")
        pose = CameraPose.of_vehicle(pos, r_nb, self.cfg.mount_body_m)
        rng = np.random.default_rng([st.seed, int(round(max(float(t_s), 0.0) * 1e6))])
        img8 = self._warp(st, pose)
        mean_rad = float(np.mean(np.square(img8[::8, ::8], dtype=np.float32))) / (255.0**2 * st.lit.scale)
        fog = self._fog_plan(st, pose)
        if fog is not None:  # meter what the sensor sees: the ground through the fog, plus the airlight
            t_mean = float(fog[0].mean())
            mean_rad = mean_rad * t_mean + float(np.mean(fog[1])) * (1.0 - t_mean)
        exp = fx.auto_exposure(mean_rad, self.cfg.sensor)
        k = exp.factor(self.cfg.sensor)
        img = img8.astype(np.float32)
        cv2.multiply(img, img, dst=img, scale=k / (255.0**2 * st.lit.scale))
        if fog is not None:
            fx.apply_fog(img, fog[0], fog[1] * np.float32(k), st.cfg.weather.veil)
        self._lamps(st, pose, img, k)
        img = fx.motion_blur(
            img,
            self._blur_shift(pose, r_nb, pos, vel_ned_m_s, omega_body_rad_s, exp.time_s),
            self.cfg.sensor.max_blur_px,
        )
        self._rain(st, img, rng, float(t_s))
        img *= self._vignette
        c = st.cfg
        if c.bloom_strength > 0 and float(img.max()) > c.bloom_threshold:
            fx.bloom(img, c.bloom_threshold, c.bloom_strength, c.bloom_sigma_px * self.cfg.width_px / 448.0)
        b = st.banks.noise[rng.integers(fx.BANK_SIZE)]
        oy, ox = rng.integers(0, 2 * fx.BANK_MARGIN_PX + 1, size=2)
        fx.sensor_noise(
            img, exp, self.cfg.sensor, b[oy : oy + self.cfg.height_px, ox : ox + self.cfg.width_px]
        )
        box = polygon_box(self.pinhole, pose, self.world.pad_corners_ned_m)
        p = self.pinhole
        return RenderedFrame(fx.to_uint8(img), box, p.fx, p.fy, p.cx, p.cy, exp.time_s, exp.gain)

    def _level_for(self, pose: CameraPose) -> int:
        """Finest level whose texel is no finer than the centre pixel's footprint and that covers the view."""
        cos_c = max(float(pose.r_cam_ned[2, 2]), 0.05)
        footprint = pose.height_m / cos_c / (self.pinhole.fx * np.sqrt(cos_c))
        base = self.world.cfg.texture.base_texel_m
        n = len(self.world.levels)
        k = int(np.clip(np.floor(np.log2(max(footprint / base, 1.0))), 0, n - 1))
        corners = self._ground_corners(pose)
        while k < n - 1:
            b = self.world.levels[k].frame.bounds_ne_m
            if corners is not None and (
                corners[:, 0].min() >= b[0]
                and corners[:, 0].max() <= b[2]
                and corners[:, 1].min() >= b[1]
                and corners[:, 1].max() <= b[3]
            ):
                break
            k += 1
        return k

    def _ground_corners(self, pose: CameraPose) -> np.ndarray | None:
        """Ground points (4, 2) of the image corners, or None when a corner looks above the horizon."""
        p = self.pinhole
        uv = np.array(
            [[0, 0], [p.width_px, 0], [p.width_px, p.height_px], [0, p.height_px]], dtype=np.float64
        )
        rays = np.column_stack([(uv[:, 0] - p.cx) / p.fx, (uv[:, 1] - p.cy) / p.fy, np.ones(4)])
        ned = rays @ pose.r_cam_ned  # rows: each ray in NED
        if np.any(ned[:, 2] <= 1e-3):
            return None
        t = pose.height_m / ned[:, 2]
        return pose.center_ned_m[:2] + ned[:, :2] * t[:, None]

    def _warp(self, st: _ConditionState, pose: CameraPose) -> np.ndarray:
        k = self._level_for(pose)
        m = warp_matrix(self.pinhole, pose, self.world.levels[k].frame.ground_from_px())
        size = (self.cfg.width_px, self.cfg.height_px)
        return cv2.warpPerspective(
            st.lit.levels[k],
            np.linalg.inv(m),
            size,
            flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP,
            borderMode=cv2.BORDER_REFLECT,
        )

    def _fog_plan(self, st: _ConditionState, pose: CameraPose) -> tuple[np.ndarray, np.ndarray] | None:
        """Transmittance on the coarse ray grid (Koschmieder: beta = 3.912 / visibility, 0 for the sky) and the
        airlight radiance (BGR); None when fog, sky and veil are all negligible."""
        wx, li = st.cfg.weather, st.cfg.lighting
        cos_down = pose.down_cosines(self._fog_rays)
        beta = 3.912 / wx.visibility_m
        sky_visible = float(cos_down.min()) <= 1e-3
        far = pose.height_m / max(float(cos_down.min()), 1e-3)
        if not sky_visible and beta * far < fx.FOG_EPS and wx.veil <= 0.0:
            return None
        air_rad = wx.fog_brightness * (li.sky + 0.3 * li.sun + 0.0003 * li.lamps)
        airlight = np.asarray(wx.fog_bgr, np.float32) * np.float32(air_rad)
        trans = np.ones(cos_down.shape, np.float32)
        if sky_visible or beta * far >= fx.FOG_EPS:
            with np.errstate(divide="ignore"):
                dist = np.where(cos_down > 1e-3, pose.height_m / np.maximum(cos_down, 1e-3), np.inf)
            trans = np.exp(-beta * dist).astype(np.float32)
        return trans, airlight

    def _lamps(self, st: _ConditionState, pose: CameraPose, img: np.ndarray, k: float) -> None:
        """Direct glare of the lamps in view: intensity / distance^2, dimmed by fog, added at their pixel."""
        lamps = st.cfg.lighting.lamps * st.cfg.light_glare
        lights = self.world.lights
        if lamps <= 0.0 or len(lights.glare) == 0:
            return
        uv, z = pose.project(self.pinhole, lights.pos_ned_m)
        d = np.linalg.norm(lights.pos_ned_m - pose.center_ned_m, axis=1)
        vis = (z > _MIN_LIGHT_DIST_M) & np.isfinite(uv).all(axis=1)
        if not vis.any():
            return
        beta = 3.912 / st.cfg.weather.visibility_m
        d = d[vis]
        amp = (
            lights.glare[vis]
            * np.float32(lamps * k)
            * np.exp(-beta * d)
            / np.maximum(d, _MIN_LIGHT_DIST_M) ** 2
        )
        fx.splat_lights(img, uv[vis], (amp[:, None] * lights.color[vis]).astype(np.float32))

    def _blur_shift(self, pose: CameraPose, r_nb, pos, vel, omega, exposure_s: float) -> np.ndarray:
        """Image motion (px) of the centre's ground point during the exposure."""
        v = _vec(vel, 3, "vel_ned_m_s")
        w = _vec(omega, 3, "omega_body_rad_s")
        earlier = CameraPose.of_vehicle(
            pos - v * exposure_s, r_nb @ rodrigues(w, -exposure_s), self.cfg.mount_body_m
        )
        cos_c = max(float(pose.r_cam_ned[2, 2]), 0.05)
        ground = pose.center_ned_m + pose.r_cam_ned[2] * (pose.height_m / cos_c)
        uv_now, _ = pose.project(self.pinhole, ground[None])
        uv_then, _ = earlier.project(self.pinhole, ground[None])
        shift = (uv_now - uv_then)[0]
        return shift if np.all(np.isfinite(shift)) else np.zeros(2)

    def _rain(self, st: _ConditionState, img: np.ndarray, rng: np.random.Generator, t_s: float) -> None:
        b, wx = st.banks, st.cfg.weather
        h, w = img.shape[:2]
        if b.streaks is not None:
            layer = b.streaks[rng.integers(fx.BANK_SIZE)]
            oy, ox = rng.integers(0, 2 * fx.BANK_MARGIN_PX + 1, size=2)
            crop = layer[oy : oy + h, ox : ox + w]
            level = wx.streak_brightness * (float(img[::8, ::8].mean()) + 0.03)
            cv2.scaleAdd(crop, level, img, dst=img)
        if b.drops is not None:
            fx.lens_drops(img, b.drops[int(t_s // wx.drop_period_s) % fx.BANK_SIZE])

    def encode(self, frame: RenderedFrame, seq: int, stamp_us: int) -> tuple[bytes, CameraHeader]:
        """Compress the image (JPEG by default; ``bgr8`` sends the pixels) and build the public header
        (msgs/camera.py)."""
        img = frame.image_bgr
        if self.cfg.encoding == "bgr8":
            ok, buf = True, np.ascontiguousarray(img)
        elif self.cfg.encoding == "jpeg":
            ok, buf = cv2.imencode(".jpg", img, [cv2.IMWRITE_JPEG_QUALITY, self.cfg.jpeg_quality])
        else:
            ok, buf = cv2.imencode(".png", img, [cv2.IMWRITE_PNG_COMPRESSION, 1])
        if not ok:
            raise RuntimeError("camera: image encoding failed")
        hdr = CameraHeader(
            seq=int(seq),
            stamp_us=int(stamp_us),
            width=img.shape[1],
            height=img.shape[0],
            encoding=self.cfg.encoding,
            fx=frame.fx,
            fy=frame.fy,
            cx=frame.cx,
            cy=frame.cy,
        )
        return buf.tobytes(), hdr


def _vec(v, n: int, name: str) -> np.ndarray:
    a = np.asarray(v, dtype=np.float64).reshape(-1)
    if a.shape != (n,) or not np.all(np.isfinite(a)):
        raise ValueError(f"{name} must be {n} finite numbers, got {v!r}")
    return a
