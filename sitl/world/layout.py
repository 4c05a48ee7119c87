"""The seeded town around the vertiport: a street grid of blocks with buildings, parking lots and parks.

Everything is generated as vector shapes in metres from ``WorldConfig.seed`` (one ``numpy`` Generator
threaded through), so the same config always gives the same town. Simplified: rooftops lie on the
ground plane (no parallax); building height only sets the length of its drawn sun shadow.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from sitl.world.config import WorldConfig
from sitl.world.pad import rooftop_helipad, vertiport_pad
from sitl.world.shapes import Layer, Light, Shape, box, circle, rect

GROUND_BGR = (88, 118, 104)
GRASS_BGR = ((58, 112, 78), (50, 104, 88), (64, 122, 96))
ASPHALT_BGR = (66, 67, 69)
PARKING_BGR = (84, 85, 87)
SIDEWALK_BGR = (160, 165, 168)
PAVED_BGR = (138, 142, 143)
PATH_BGR = (140, 168, 184)
MARK_WHITE = (215, 216, 218)
ROOF_BGR = ((146, 150, 152), (58, 60, 62), (214, 217, 218), (74, 108, 82), (62, 88, 164), (118, 110, 104))
CAR_BGR = (
    (225, 226, 228),
    (32, 32, 34),
    (172, 174, 178),
    (108, 110, 114),
    (38, 40, 168),
    (140, 70, 36),
    (60, 90, 50),
    (40, 130, 190),
)
TREE_BGR = ((40, 84, 52), (46, 96, 66), (34, 74, 58))
SODIUM = (0.35, 0.72, 1.0)
LED_WHITE = (0.95, 0.97, 1.0)


@dataclass
class Scene:
    """The town: shapes in draw order, lights, and shadow casters (footprint, height, is_solid)."""

    shapes: list[Shape] = field(default_factory=list)
    lights: list[Light] = field(default_factory=list)
    casters: list[tuple[np.ndarray, float, bool]] = field(default_factory=list)
    background_bgr: tuple[int, int, int] = GROUND_BGR

    def add(self, pts: np.ndarray, color, layer: Layer = Layer.ALBEDO) -> None:
        self.shapes.append(Shape(pts, tuple(color), layer))


def _road_lines(center: float, clear_m: float, cfg: WorldConfig, rng: np.random.Generator) -> list[float]:
    """Road centre lines along one axis: the pad's block keeps ``clear_m`` either side of the pad."""
    step_lo, step_hi = cfg.block_size_m
    lines = []
    for sign in (-1.0, 1.0):
        pos = center + sign * (clear_m + cfg.road_width_m / 2 + rng.uniform(0.0, 12.0))
        while abs(pos) < cfg.extent_m:
            lines.append(pos)
            pos += sign * (rng.uniform(step_lo, step_hi) + cfg.road_width_m + 2 * cfg.sidewalk_m)
    return sorted(lines)


def _car(scene: Scene, ctr, heading: float, rng: np.random.Generator, lit: bool) -> None:
    color = CAR_BGR[rng.integers(len(CAR_BGR))]
    body = rect(ctr, 4.5, 1.85, heading)
    scene.add(body, color)
    fwd = np.array([np.cos(heading), np.sin(heading)])
    scene.add(rect(np.asarray(ctr) + 0.55 * fwd, 0.9, 1.55, heading), (40, 42, 45))
    scene.add(rect(np.asarray(ctr) - 1.35 * fwd, 0.55, 1.5, heading), (48, 50, 52))
    scene.casters.append((body, 1.5, True))
    if lit:
        side = np.array([-fwd[1], fwd[0]]) * 0.7
        for s in (-1, 1):
            hn, he = np.asarray(ctr) + 2.3 * fwd + s * side
            tn, te = np.asarray(ctr) - 2.3 * fwd + s * side
            scene.lights.append(Light(hn, he, 0.7, LED_WHITE, 0.002, 120.0))
            scene.lights.append(Light(tn, te, 0.8, (0.1, 0.1, 1.0), 0.0, 30.0))


def _tree(scene: Scene, ctr, rng: np.random.Generator, sun_ne: np.ndarray) -> None:
    """A crown of a few overlapping leaf clusters, lit on the sun side; its shadow falls away from the sun."""
    r = rng.uniform(2.0, 4.8)
    base = np.asarray(TREE_BGR[rng.integers(len(TREE_BGR))], dtype=float)
    scene.add(circle(ctr, r, 28), base * 0.85)
    for _ in range(4):
        off = rng.normal(0.0, 0.3 * r, size=2) + 0.15 * r * sun_ne
        scene.add(circle(np.asarray(ctr) + off, r * rng.uniform(0.35, 0.6), 20), base * rng.uniform(1.0, 1.3))
    scene.casters.append((circle(ctr, r, 28), rng.uniform(6.0, 12.0), False))


def _roads(scene: Scene, n_lines: list[float], e_lines: list[float], cfg: WorldConfig, rng) -> None:
    w, ext = cfg.road_width_m, cfg.extent_m
    for y in n_lines:
        scene.add(box(y - w / 2, -ext, y + w / 2, ext), ASPHALT_BGR)
    for x in e_lines:
        scene.add(box(-ext, x - w / 2, ext, x + w / 2), ASPHALT_BGR)
    for y in n_lines:
        _road_segments(scene, y, [-ext, *e_lines, ext], True, cfg, rng)
    for x in e_lines:
        _road_segments(scene, x, [-ext, *n_lines, ext], False, cfg, rng)


def _road_segments(
    scene: Scene, at: float, cross: list[float], east_west: bool, cfg: WorldConfig, rng
) -> None:
    """Markings, crosswalks, lamps and traffic on one road between its intersections."""
    w = cfg.road_width_m

    def ne(along: float, across: float):
        return (at + across, along) if east_west else (along, at + across)

    heading = np.pi / 2 if east_west else 0.0
    for a0, a1 in zip(cross[:-1], cross[1:], strict=True):
        s0, s1 = a0 + w / 2 + 4.0, a1 - w / 2 - 4.0
        if s1 - s0 < 6.0:
            continue
        for d in np.arange(s0, s1 - 3.0, 9.0):
            scene.add(rect(ne(d + 1.5, 0.0), 3.0, 0.15, heading), MARK_WHITE)
        for side in (-1, 1):
            scene.add(rect(ne((s0 + s1) / 2, side * (w / 2 - 0.6)), s1 - s0, 0.15, heading), MARK_WHITE)
            for k in np.arange(-w / 2 + 1.0, w / 2 - 0.5, 1.2):
                end = s0 - 2.0 if side < 0 else s1 + 2.0
                scene.add(rect(ne(end, k + 0.3), 3.0, 0.55, heading), MARK_WHITE)
        for i, d in enumerate(np.arange(s0, s1, cfg.street_light_spacing_m)):
            n, e = ne(d, (1 if i % 2 else -1) * (w / 2 + 1.0))
            scene.lights.append(Light(n, e, 8.0, SODIUM, 0.02, 700.0))
        for _ in range(rng.poisson((s1 - s0) / 45.0)):
            lane = rng.choice([-1, 1]) * w / 4
            _car(scene, ne(rng.uniform(s0, s1), lane), heading + (np.pi if lane < 0 else 0.0), rng, True)


def _sidewalk_and_ground(scene: Scene, cell, cfg: WorldConfig, ground) -> tuple[float, float, float, float]:
    n0, e0, n1, e1 = cell
    scene.add(box(n0, e0, n1, e1), SIDEWALK_BGR)
    sw = cfg.sidewalk_m
    inner = (n0 + sw, e0 + sw, n1 - sw, e1 - sw)
    scene.add(box(*inner), ground)
    return inner


def _building(scene: Scene, lot, rng: np.random.Generator) -> None:
    n0, e0, n1, e1 = lot
    m = rng.uniform(1.5, 4.0, size=4)
    fp = (n0 + m[0], e0 + m[1], n1 - m[2], e1 - m[3])
    if fp[2] - fp[0] < 6 or fp[3] - fp[1] < 6:
        return
    roof = ROOF_BGR[rng.integers(len(ROOF_BGR))]
    parapet = tuple(int(c * 0.72) for c in roof)
    scene.add(box(*fp), parapet)
    scene.add(box(fp[0] + 0.5, fp[1] + 0.5, fp[2] - 0.5, fp[3] - 0.5), roof)
    scene.casters.append((box(*fp), rng.uniform(8.0, 42.0), True))
    for _ in range(rng.integers(1, 6)):
        c = (rng.uniform(fp[0] + 3, fp[2] - 3), rng.uniform(fp[1] + 3, fp[3] - 3))
        unit = rect(c, rng.uniform(1.5, 4.5), rng.uniform(1.5, 3.5))
        scene.add(unit, (178, 182, 184))
        scene.casters.append((unit, 1.8, True))
    if rng.random() < 0.35 and fp[2] - fp[0] > 14:
        for k in np.arange(fp[0] + 3, fp[2] - 4, 2.4):
            scene.add(box(k, fp[1] + 3, k + 1.9, (fp[1] + fp[3]) / 2), (96, 52, 34))
    if rng.random() < 0.5:
        c = ((fp[0] + fp[2]) / 2, (fp[1] + fp[3]) / 2 + rng.uniform(-3, 3))
        sky = rect(c, 2.5, 5.0)
        scene.add(sky, (95, 92, 86))
        scene.add(sky, (200, 0, 0), Layer.EMISSIVE)


def _buildings_block(scene: Scene, inner, rng) -> None:
    n0, e0, n1, e1 = inner
    scene.add(box(*inner), PAVED_BGR)
    k = int(rng.integers(1, 4))
    if n1 - n0 > e1 - e0:
        cuts = np.linspace(n0, n1, k + 1)
        lots = [(cuts[i], e0, cuts[i + 1], e1) for i in range(k)]
    else:
        cuts = np.linspace(e0, e1, k + 1)
        lots = [(n0, cuts[i], n1, cuts[i + 1]) for i in range(k)]
    for lot in lots:
        _building(scene, lot, rng)


def _parking_block(scene: Scene, inner, rng) -> None:
    n0, e0, n1, e1 = inner
    scene.add(box(n0 + 1, e0 + 1, n1 - 1, e1 - 1), PARKING_BGR)
    for row_n in np.arange(n0 + 3.0, n1 - 8.0, 16.5):
        for sn, dn in ((row_n, 2.5), (row_n + 10.5, 2.5)):
            for e in np.arange(e0 + 3.0, e1 - 3.0, 2.6):
                scene.add(rect((sn + dn, e), 5.0, 0.1), MARK_WHITE)
                if rng.random() < 0.7 and e + 2.6 < e1 - 3:
                    _car(
                        scene, (sn + dn + rng.normal(0, 0.15), e + 1.3), rng.choice([0.0, np.pi]), rng, False
                    )
        scene.lights.append(Light(row_n + 8.0, (e0 + e1) / 2, 9.0, LED_WHITE, 0.03, 700.0))


def _park_block(scene: Scene, inner, rng, sun_ne) -> None:
    n0, e0, n1, e1 = inner
    scene.add(box(*inner), GRASS_BGR[rng.integers(len(GRASS_BGR))])
    ctr = ((n0 + n1) / 2, (e0 + e1) / 2)
    diag = float(np.hypot(n1 - n0, e1 - e0))
    for ang in rng.uniform(0, np.pi, size=rng.integers(1, 3)):
        scene.add(rect(ctr, diag, 2.5, ang), PATH_BGR)
    if rng.random() < 0.3:
        scene.add(circle(ctr, min(n1 - n0, e1 - e0) * 0.18, 40), (92, 84, 64))
    for _ in range(int((n1 - n0) * (e1 - e0) / 150)):
        _tree(scene, (rng.uniform(n0 + 3, n1 - 3), rng.uniform(e0 + 3, e1 - 3)), rng, sun_ne)


def _vertiport_block(scene: Scene, inner, cfg: WorldConfig, rng, sun_ne) -> None:
    n0, e0, n1, e1 = inner
    scene.add(box(*inner), GRASS_BGR[0])
    p = cfg.pad
    half = p.apron_size_m / 2
    term = (p.north_m - half, p.east_m + half + 6.0, p.north_m + half, min(e1 - 2.0, p.east_m + half + 20.0))
    if term[3] - term[1] > 6:
        scene.add(box(*term), ROOF_BGR[2])
        scene.casters.append((box(*term), 7.0, True))
    for _ in range(12):
        n, e = rng.uniform(n0 + 3, n1 - 3), rng.uniform(e0 + 3, e1 - 3)
        if abs(n - p.north_m) > half + 6 or abs(e - p.east_m) > half + 24:
            _tree(scene, (n, e), rng, sun_ne)


def build_scene(cfg: WorldConfig) -> Scene:
    """The whole town as shapes, lights and shadow casters, deterministic in ``cfg.seed``."""
    rng = np.random.default_rng(cfg.seed)
    scene = Scene(background_bgr=GROUND_BGR if cfg.surroundings else (92, 150, 118))
    az = np.deg2rad(cfg.sun_azimuth_deg)
    sun_ne = np.array([np.cos(az), np.sin(az)])
    pad_shapes, pad_lights = vertiport_pad(cfg.pad)
    if cfg.surroundings:
        clear = cfg.pad.apron_size_m / 2 + 28.0
        n_lines = _road_lines(cfg.pad.north_m, clear, cfg, rng)
        e_lines = _road_lines(cfg.pad.east_m, clear, cfg, rng)
        _blocks(scene, n_lines, e_lines, cfg, rng, sun_ne)
        _roads(scene, n_lines, e_lines, cfg, rng)
    scene.shapes += pad_shapes
    scene.lights += pad_lights
    if cfg.surroundings and cfg.distractor.enabled:
        d_shapes, d_lights, roof = rooftop_helipad(cfg.distractor)
        scene.shapes += d_shapes
        scene.lights += d_lights
        scene.casters.append((roof, 30.0, True))
    scene.shapes += _shadow_shapes(scene.casters, cfg)
    return scene


def _blocks(scene: Scene, n_lines, e_lines, cfg: WorldConfig, rng, sun_ne) -> None:
    w, ext, d = cfg.road_width_m / 2, cfg.extent_m, cfg.distractor
    ns = [-ext - w, *n_lines, ext + w]
    es = [-ext - w, *e_lines, ext + w]
    for i in range(len(ns) - 1):
        for j in range(len(es) - 1):
            cell = (ns[i] + w, es[j] + w, ns[i + 1] - w, es[j + 1] - w)
            has = lambda n, e, c=cell: c[0] < n < c[2] and c[1] < e < c[3]  # noqa: E731
            if has(cfg.pad.north_m, cfg.pad.east_m):
                _vertiport_block(
                    scene, _sidewalk_and_ground(scene, cell, cfg, GRASS_BGR[0]), cfg, rng, sun_ne
                )
                continue
            inner = _sidewalk_and_ground(scene, cell, cfg, GROUND_BGR)
            u = rng.random()
            if d.enabled and has(d.north_m, d.east_m):
                scene.add(box(*inner), PAVED_BGR)
            elif u < cfg.building_fraction:
                _buildings_block(scene, inner, rng)
            elif u < cfg.building_fraction + cfg.parking_fraction:
                _parking_block(scene, inner, rng)
            else:
                _park_block(scene, inner, rng, sun_ne)


def _shadow_shapes(casters, cfg: WorldConfig) -> list[Shape]:
    """Sun shadows: each caster's footprint swept away from the sun, its own top left lit; low ones first."""
    az, el = np.deg2rad(cfg.sun_azimuth_deg), np.deg2rad(cfg.sun_elevation_deg)
    away = -np.array([np.cos(az), np.sin(az)]) / np.tan(el)
    out = []
    for pts, height, solid in sorted(casters, key=lambda c: c[1]):
        moved = pts + height * away
        if solid:
            hull = np.concatenate([pts, moved])
            hull = hull[_convex_hull_idx(hull)]
            out.append(Shape(hull, (255, 0, 0), Layer.SHADOW))
        else:
            out.append(Shape(moved, (230, 0, 0), Layer.SHADOW))
        out.append(Shape(pts, (0, 0, 0), Layer.SHADOW))
    return out


def _convex_hull_idx(pts: np.ndarray) -> list[int]:
    """Indices of the convex hull (monotone chain), so shadows need no cv2 call per caster."""
    order = np.lexsort((pts[:, 1], pts[:, 0]))

    def half(idx):
        h: list[int] = []
        for i in idx:
            while len(h) >= 2:
                a, b = pts[h[-2]], pts[h[-1]]
                if (b[0] - a[0]) * (pts[i][1] - a[1]) - (b[1] - a[1]) * (pts[i][0] - a[0]) > 0:
                    break
                h.pop()
            h.append(int(i))
        return h

    lower, upper = half(order), half(order[::-1])
    return lower[:-1] + upper[:-1]
