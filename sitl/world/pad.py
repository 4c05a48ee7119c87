"""The target vertiport pad and the rooftop-helipad distractor, as shapes and lights.

The vertiport follows the FAA/EASA vertiport idea rather than the classic satellite helipad the
detector is trained on: a dark square touchdown area (TLOF) on a light concrete apron, white dashed
edge markings, yellow corner brackets, a yellow touchdown circle and a white H, green edge lights and
floodlight poles. The distractor is the classic look (white H in a white circle on a grey roof, red
obstruction lights), so a detector that learned "H in a circle" has something to confuse it with.
"""

from __future__ import annotations

import numpy as np

from sitl.world.config import DistractorConfig, PadConfig
from sitl.world.shapes import Light, Shape, box, circle, rect

APRON_BGR = (172, 176, 178)
APRON_JOINT_BGR = (140, 144, 146)
TLOF_BGR = (72, 78, 76)
WHITE_BGR = (232, 234, 235)
YELLOW_BGR = (30, 185, 235)
GREEN_LIGHT = (0.35, 1.0, 0.45)
FLOOD_LIGHT = (0.85, 0.95, 1.0)
RED_LIGHT = (0.15, 0.2, 1.0)


def _place(pts_local: np.ndarray, center_ne: tuple[float, float], heading_rad: float) -> np.ndarray:
    """Rotate pad-local (forward, right) metres by the heading and move them to the pad centre."""
    c, s = np.cos(heading_rad), np.sin(heading_rad)
    rot = np.array([[c, -s], [s, c]])
    return pts_local @ rot.T + np.asarray(center_ne)


def _h_marking(height_m: float, width_m: float, stroke_m: float) -> list[np.ndarray]:
    """The H as three rectangles in pad-local (forward, right) metres, legs along forward."""
    half_w = width_m / 2 - stroke_m / 2
    legs = [rect((0.0, -half_w), height_m, stroke_m), rect((0.0, half_w), height_m, stroke_m)]
    return [*legs, rect((0.0, 0.0), stroke_m, width_m - stroke_m)]


def _edge_dashes(side_m: float, width_m: float, dash_m: float) -> list[np.ndarray]:
    """Dashes along the four edges of a square of ``side_m``, centred on the edge line, corners left free."""
    out = []
    half = side_m / 2 - width_m / 2
    n_dash = max(1, int((side_m - 4 * dash_m) // (2 * dash_m)))
    span = (n_dash - 1) * 2 * dash_m
    for k in range(n_dash):
        t = -span / 2 + k * 2 * dash_m
        out += [rect((half, t), width_m, dash_m), rect((-half, t), width_m, dash_m)]
        out += [rect((t, half), dash_m, width_m), rect((t, -half), dash_m, width_m)]
    return out


def _corner_brackets(side_m: float, width_m: float, arm_m: float) -> list[np.ndarray]:
    out = []
    h = side_m / 2 - width_m / 2
    for sn in (-1, 1):
        for se in (-1, 1):
            out.append(rect((sn * h, se * (h - arm_m / 2 + width_m / 2)), width_m, arm_m))
            out.append(rect((sn * (h - arm_m / 2 + width_m / 2), se * h), arm_m, width_m))
    return out


def vertiport_pad(cfg: PadConfig) -> tuple[list[Shape], list[Light]]:
    """Apron, TLOF with markings, edge lights and floodlights of the target pad."""
    ctr = (cfg.north_m, cfg.east_m)
    hd = np.deg2rad(cfg.heading_deg)
    s = cfg.tlof_size_m
    local: list[tuple[np.ndarray, tuple]] = [(rect((0, 0), cfg.apron_size_m, cfg.apron_size_m), APRON_BGR)]
    joint = np.arange(-cfg.apron_size_m / 2 + 5.0, cfg.apron_size_m / 2, 5.0)
    for j in joint:
        local.append((rect((j, 0), 0.06, cfg.apron_size_m), APRON_JOINT_BGR))
        local.append((rect((0, j), cfg.apron_size_m, 0.06), APRON_JOINT_BGR))
    local.append((rect((0, 0), s, s), TLOF_BGR))
    local += [(p, WHITE_BGR) for p in _edge_dashes(s, 0.05 * s / 2, 0.08 * s)]
    local += [(p, YELLOW_BGR) for p in _corner_brackets(s - 0.1 * s, 0.025 * s, 0.12 * s)]
    ring_r, ring_w = 0.33 * s, 0.04 * s
    local += [(circle((0, 0), ring_r, 96), YELLOW_BGR), (circle((0, 0), ring_r - ring_w, 96), TLOF_BGR)]
    local += [(p, WHITE_BGR) for p in _h_marking(0.3 * s, 0.2 * s, 0.04 * s)]
    shapes = [Shape(_place(p, ctr, hd), c) for p, c in local]
    return shapes, _pad_lights(cfg)


def _pad_lights(cfg: PadConfig) -> list[Light]:
    lights = []
    s = cfg.tlof_size_m / 2 + 0.3
    ctr = np.array([cfg.north_m, cfg.east_m])
    perim = 8 * s
    for k in range(cfg.perimeter_lights):
        d = (k + 0.5) * perim / cfg.perimeter_lights
        side, t = divmod(d, 2 * s)
        t -= s
        local = [(s, t), (t, -s), (-s, -t), (-t, s)][int(side) % 4]
        n, e = _place(np.array([local]), tuple(ctr), np.deg2rad(cfg.heading_deg))[0]
        lights.append(Light(n, e, 0.2, GREEN_LIGHT, intensity=0.0004, glare=150.0))
    r = cfg.apron_size_m / 2 + 3.0
    for k in range(cfg.floodlights):
        a = np.deg2rad(cfg.heading_deg) + np.pi / 4 + 2 * np.pi * k / max(cfg.floodlights, 1)
        lights.append(Light(ctr[0] + r * np.cos(a), ctr[1] + r * np.sin(a), 10.0, FLOOD_LIGHT, 0.15, 900.0))
    return lights


def rooftop_helipad(cfg: DistractorConfig) -> tuple[list[Shape], list[Light], np.ndarray]:
    """A classic rooftop helipad (white H in a white circle, white square border) with red corner lights.

    Returns shapes, lights and the roof footprint (the caller casts the building's shadow from it).
    """
    ctr = (cfg.north_m, cfg.east_m)
    s = cfg.size_m
    roof = s + 10.0
    shapes = [
        Shape(
            box(ctr[0] - roof / 2, ctr[1] - roof / 2, ctr[0] + roof / 2, ctr[1] + roof / 2), (120, 122, 118)
        ),
        Shape(rect(ctr, s, s), WHITE_BGR),
        Shape(rect(ctr, s - 0.8, s - 0.8), (98, 104, 100)),
        Shape(circle(ctr, 0.4 * s), WHITE_BGR),
        Shape(circle(ctr, 0.4 * s - 0.6), (98, 104, 100)),
    ]
    shapes += [Shape(p + np.asarray(ctr), WHITE_BGR) for p in _h_marking(0.4 * s, 0.26 * s, 0.06 * s)]
    h = roof / 2 - 0.5
    lights = [
        Light(ctr[0] + a * h, ctr[1] + b * h, 0.5, RED_LIGHT, 0.0003, 400.0) for a in (-1, 1) for b in (-1, 1)
    ]
    return shapes, lights, shapes[0].pts_ne_m
