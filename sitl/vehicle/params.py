"""GUAM Lift+Cruise airframe figures, converted from GUAM's imperial units to SI in this one place.

``VehicleParams`` is static (a NamedTuple of numpy arrays and floats, closed over by the jitted step):
mass properties, the 8 lift rotors + pusher layout, the propeller cT/cP(J) polynomials, the lifting
panels (wing halves, horizontal tail halves, fin) with their control surfaces, fuselage drag, gear
points and wind settings from ``VehicleConfig``.

Simplified relative to GUAM (see also ``forces.py``): GUAM's rotor z positions range over -6.73..-9.3 ft;
here outer rotors sit at -6.73 ft and inner at -9.3 ft. The CG is placed at the mean rotor station so
equal rotor speeds trim pitch at hover. Tail and fin areas/arms and the flap effectiveness factors are
estimates sized from the published geometry, not GUAM's aero tables.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from sitl.vehicle.config import VehicleConfig

FT_M = 0.3048
SLUG_KG = 14.5939029
SLUG_FT2_KGM2 = SLUG_KG * FT_M**2
G0_M_S2 = 32.174 * FT_M

MASS_KG = 181.789 * SLUG_KG
INERTIA_KGM2 = (
    np.array([[13052.0, 58.0, -2969.0], [58.0, 16661.0, -986.0], [-2969.0, -986.0, 24735.0]]) * SLUG_FT2_KGM2
)

LIFT_ROTOR_DIAMETER_M = 10.0 * FT_M
PUSHER_DIAMETER_M = 9.0 * FT_M
CT_POLY = (-0.14174, -0.09601, 0.12385)  # cT(J) = a J^2 + b J + c
CP_POLY = (-0.07417, 0.00299, 0.05013)
J_RANGE = (-0.3, 1.0)  # advance-ratio clip: beyond it the polynomials leave their fitted range
INNER_CANT_RAD = np.deg2rad(8.0)

# Lift rotors, GUAM station (ft, body x fwd, y right, z down): outer/inner, front/rear, left/right.
_ROTOR_STATIONS_FT = np.array(
    [
        [-5.07, -18.75, -6.73],  # 0 front-left outer
        [-4.63, -8.45, -9.30],  # 1 front-left inner
        [-4.63, 8.45, -9.30],  # 2 front-right inner
        [-5.07, 18.75, -6.73],  # 3 front-right outer
        [-19.20, -18.75, -6.73],  # 4 rear-left outer
        [-18.76, -8.45, -9.30],  # 5 rear-left inner
        [-18.76, 8.45, -9.30],  # 6 rear-right inner
        [-19.20, 18.75, -6.73],  # 7 rear-right outer
    ]
)
_PUSHER_STATION_FT = np.array([-31.94, 0.0, -7.79])
_CG_STATION_FT = np.array([_ROTOR_STATIONS_FT[:, 0].mean(), 0.0, -6.0])
# Spin sense about the thrust axis: mirror pairs and front/rear pairs counter-rotate (yaw-neutral at trim).
_LIFT_SPIN = np.array([1.0, -1.0, 1.0, -1.0, -1.0, 1.0, -1.0, 1.0])
_PUSHER_SPIN = 1.0

# Aero reference geometry.
WING_SPAN_M = 47.5 * FT_M
WING_AREA_M2 = 186.0 * FT_M**2
WING_CHORD_M = 3.18 * FT_M


def _rotor_axes() -> np.ndarray:
    """Unit thrust axes (body frame) of the 9 rotors: lift rotors up (-z), inner ones canted +-8 deg outboard."""
    axes = np.zeros((9, 3))
    for i, st in enumerate(_ROTOR_STATIONS_FT):
        cant = INNER_CANT_RAD if i in (1, 2, 5, 6) else 0.0
        side = np.sign(st[1])
        axes[i] = [0.0, side * np.sin(cant), -np.cos(cant)]
    axes[8] = [1.0, 0.0, 0.0]
    return axes


def _panels() -> dict[str, np.ndarray]:
    """Lifting panels: wing halves, horizontal-tail halves and fin, each with one control surface.

    Columns of the returned arrays are per panel: position (m, from CG), chord axis, normal axis (lift acts
    in the chord-normal plane), area, lift slope, incidence, max lift coefficient, surface effectiveness.
    """
    ar_wing = WING_SPAN_M**2 / WING_AREA_M2
    cla_wing = 2 * np.pi * ar_wing / (ar_wing + 2.0)
    tail_area, fin_area = 4.3, 2.8
    ar_tail = 3.5
    cla_tail = 2 * np.pi * ar_tail / (ar_tail + 2.0)
    cg = _CG_STATION_FT * FT_M
    wing_x, tail_x = -12.2 * FT_M, -29.0 * FT_M
    y_half = WING_SPAN_M / 4.0
    pos = (
        np.array(
            [
                [wing_x, -y_half, -9.0 * FT_M],
                [wing_x, y_half, -9.0 * FT_M],
                [tail_x, -1.2, -8.0 * FT_M],
                [tail_x, 1.2, -8.0 * FT_M],
                [tail_x, 0.0, -11.0 * FT_M],
            ]
        )
        - cg
    )
    chord = np.tile([1.0, 0.0, 0.0], (5, 1))
    normal = np.array([[0, 0, 1.0], [0, 0, 1.0], [0, 0, 1.0], [0, 0, 1.0], [0, 1.0, 0]])
    return {
        "pos": pos,
        "chord": chord,
        "normal": normal,
        "area": np.array([WING_AREA_M2 / 2, WING_AREA_M2 / 2, tail_area / 2, tail_area / 2, fin_area]),
        "cla": np.array([cla_wing, cla_wing, cla_tail, cla_tail, cla_tail]),
        "incidence": np.deg2rad([4.0, 4.0, 0.0, 0.0, 0.0]),
        "cl_max": np.array([1.5, 1.5, 1.0, 1.0, 1.0]),
        "tau": np.array([0.45, 0.45, 0.5, 0.5, 0.5]),
        "cd0": np.array([0.012, 0.012, 0.01, 0.01, 0.01]),
        "k_induced": np.array([1 / (np.pi * 0.8 * ar_wing)] * 2 + [1 / (np.pi * 0.8 * ar_tail)] * 3),
    }


class VehicleParams(NamedTuple):
    """Static parameters (SI, body frame x fwd / y right / z down, positions from the CG)."""

    mass_kg: float
    inertia_kgm2: np.ndarray  # (3, 3)
    inertia_inv: np.ndarray  # (3, 3)
    gravity_m_s2: float
    rotor_pos_m: np.ndarray  # (9, 3)
    rotor_in: np.ndarray  # (6, 9) [v_air, omega] -> axial inflow at each hub
    rotor_out: np.ndarray  # (18, 6) [thrust, reaction torque] -> [force, moment]
    panel_in: np.ndarray  # (6, 10) [v_air, omega] -> [chordwise, normal] flow at each panel
    panel_out: np.ndarray  # (10, 6) [chord force, normal force] -> [force, moment]
    gear_in: np.ndarray  # (6, 12) [v_body, omega] -> body velocity of each gear point (x4, y4, z4)
    gear_out: np.ndarray  # (12, 6) body force components at the points (x4, y4, z4) -> [force, moment]
    rotor_axis: np.ndarray  # (9, 3) unit thrust directions
    rotor_spin: np.ndarray  # (9,) +-1 spin sense about the thrust axis
    rotor_diameter_m: np.ndarray  # (9,)
    panel: dict  # see _panels()
    fuselage_cda_m2: np.ndarray  # (3,) drag area along body x, y, z
    gear_pos_m: np.ndarray  # (4, 3)
    gear_k: float
    gear_c: float
    gear_mu: float
    gear_slip_m_s: float
    rotor_tau_s: float
    rotor_max_rad_s: float
    surface_bw: float
    surface_rate_max: float
    surface_max: float
    home_alt_m: float
    wind_steady_ned: np.ndarray  # (3,)
    turb_sigma_m_s: float
    turb_min_length_m: float
    integrator: str  # config.Integrator


def _load_maps(pos: np.ndarray, dirs: list[np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """Linear maps of point loads: [v, omega] -> flow along each direction at each point, and
    force magnitudes along those directions -> total [force, moment] about the CG.

    Precomputed so that, batched, these are matrix products with constants instead of many tiny ops."""
    cols_in, rows_out = [], []
    for d in dirs:
        for r, e in zip(pos, d, strict=True):
            cols_in.append(np.concatenate([e, np.cross(r, e)]))  # (v + w x r).e = v.e + w.(r x e)
            rows_out.append(np.concatenate([e, np.cross(r, e)]))
    return np.array(cols_in).T, np.array(rows_out)


def make_params(cfg: VehicleConfig) -> VehicleParams:
    """Build the static parameters from GUAM's figures plus the tunables of ``cfg``."""
    cg = _CG_STATION_FT * FT_M
    rotor_pos = np.vstack([_ROTOR_STATIONS_FT * FT_M - cg, (_PUSHER_STATION_FT * FT_M - cg)[None]])
    g = cfg.gear
    gear = np.array(
        [[sx * g.half_base_m, sy * g.half_track_m, g.height_m] for sx in (1, -1) for sy in (-1, 1)]
    )
    axes, panel = _rotor_axes(), _panels()
    rotor_in, rotor_out = _load_maps(rotor_pos, [axes])
    reaction = np.hstack([np.zeros((9, 3)), axes])  # a torque along the axis: moment only
    panel_in, panel_out = _load_maps(panel["pos"], [panel["chord"], panel["normal"]])
    unit = [np.tile(np.eye(3)[a], (4, 1)) for a in range(3)]
    gear_in, gear_out = _load_maps(gear, unit)
    return VehicleParams(
        mass_kg=float(MASS_KG),
        inertia_kgm2=INERTIA_KGM2,
        inertia_inv=np.linalg.inv(INERTIA_KGM2),
        gravity_m_s2=float(G0_M_S2),
        rotor_pos_m=rotor_pos,
        rotor_in=rotor_in,
        rotor_out=np.vstack([rotor_out, reaction]),
        panel_in=panel_in,
        panel_out=panel_out,
        gear_in=gear_in,
        gear_out=gear_out,
        rotor_axis=axes,
        rotor_spin=np.append(_LIFT_SPIN, _PUSHER_SPIN),
        rotor_diameter_m=np.array([LIFT_ROTOR_DIAMETER_M] * 8 + [PUSHER_DIAMETER_M]),
        panel=panel,
        fuselage_cda_m2=np.array([0.6, 6.0, 8.0]),
        gear_pos_m=gear,
        gear_k=g.stiffness_n_m,
        gear_c=g.damping_n_s_m,
        gear_mu=g.friction_coeff,
        gear_slip_m_s=g.friction_slip_m_s,
        rotor_tau_s=cfg.actuators.rotor_time_constant_s,
        rotor_max_rad_s=cfg.actuators.rotor_speed_max_rad_s,
        surface_bw=cfg.actuators.surface_bandwidth_rad_s,
        surface_rate_max=cfg.actuators.surface_rate_max_rad_s,
        surface_max=cfg.actuators.surface_max_rad,
        home_alt_m=cfg.home_altitude_msl_m,
        wind_steady_ned=np.array(cfg.wind.steady_ned_m_s),
        turb_sigma_m_s=cfg.wind.turbulence_sigma_m_s,
        turb_min_length_m=cfg.wind.min_length_scale_m,
        integrator=cfg.integrator,
    )
