"""Forces and moments on the GUAM Lift+Cruise: rotors, lifting panels, fuselage, landing gear; ISA air.

All functions are pure and jittable; vectors are body frame (x fwd, y right, z down) unless named ``_ned``.

Simplified relative to GUAM (whose aero comes from a vortex-lattice/polynomial database):
- Rotors use GUAM's cT/cP(J) polynomials with J from the axial inflow at each hub only; edgewise-flow
  effects (in-plane H-force, rotor flapping) and rotor-on-wing/tail interference are not modelled.
- The wing, horizontal tail and fin are five lifting panels (strip theory at one station each) with a
  tanh-saturated lift curve (soft stall), parabolic induced drag and flat-plate cross-flow drag; each
  panel's control surface shifts its effective angle of attack (flaperons, elevators, rudder).
- The fuselage is a drag area per body axis; no fuselage lift or moments.
- Landing gear: four spring-damper contact points with smoothed Coulomb friction on a flat ground at down = 0.
Smooth square roots (with a small epsilon) keep every function differentiable at zero airspeed.
"""

from __future__ import annotations

import jax.numpy as jnp

from sitl.vehicle.params import CP_POLY, CT_POLY, J_RANGE, VehicleParams

_EPS_V2 = 1e-4  # m^2/s^2, keeps sqrt differentiable at rest
_N_MIN = 0.5  # rev/s, floor of n in J = V/(nD); thrust still scales with n^2 -> 0


def quat_to_dcm(q: jnp.ndarray) -> jnp.ndarray:
    """Body-to-NED rotation matrix of a unit quaternion (w, x, y, z)."""
    w, x, y, z = q[0], q[1], q[2], q[3]
    return jnp.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


def isa_density(alt_m: jnp.ndarray) -> jnp.ndarray:
    """ISA troposphere air density (kg/m^3) at geopotential altitude ``alt_m``."""
    temp_k = 288.15 - 0.0065 * jnp.clip(alt_m, -500.0, 11000.0)
    press_pa = 101325.0 * (temp_k / 288.15) ** 5.25588
    return press_pa / (287.053 * temp_k)


def rotor_loads(p: VehicleParams, v_air: jnp.ndarray, omega: jnp.ndarray, rotor: jnp.ndarray, rho):
    """Total force and moment of the 9 rotors given air-relative body velocity and rotor speeds (rad/s)."""
    v_hub = v_air[None, :] + jnp.cross(omega[None, :], p.rotor_pos_m)
    v_axial = jnp.sum(v_hub * p.rotor_axis, axis=1)
    n = jnp.maximum(rotor, 0.0) / (2 * jnp.pi)
    d = p.rotor_diameter_m
    adv = jnp.clip(v_axial / (jnp.maximum(n, _N_MIN) * d), *J_RANGE)
    ct = (CT_POLY[0] * adv + CT_POLY[1]) * adv + CT_POLY[2]
    cp = (CP_POLY[0] * adv + CP_POLY[1]) * adv + CP_POLY[2]
    thrust = ct * rho * n * n * d**4
    torque = cp / (2 * jnp.pi) * rho * n * n * d**5
    f_each = thrust[:, None] * p.rotor_axis
    m_each = jnp.cross(p.rotor_pos_m, f_each) - (p.rotor_spin * torque)[:, None] * p.rotor_axis
    return jnp.sum(f_each, axis=0), jnp.sum(m_each, axis=0)


def panel_loads(p: VehicleParams, v_air: jnp.ndarray, omega: jnp.ndarray, surface: jnp.ndarray, rho):
    """Force and moment of the five lifting panels (wing halves, tail halves, fin) with their surfaces."""
    pn = p.panel
    v_loc = v_air[None, :] + jnp.cross(omega[None, :], pn["pos"])
    u = jnp.sum(v_loc * pn["chord"], axis=1)
    w = jnp.sum(v_loc * pn["normal"], axis=1)
    speed = jnp.sqrt(u * u + w * w + _EPS_V2)
    sin_a, cos_a = w / speed, u / speed
    shift = pn["incidence"] + pn["tau"] * surface
    sin_e = sin_a * jnp.cos(shift) + cos_a * jnp.sin(shift)
    cos_e = cos_a * jnp.cos(shift) - sin_a * jnp.sin(shift)
    cl = pn["cl_max"] * jnp.tanh(pn["cla"] * sin_e * cos_e / pn["cl_max"])
    cd = pn["cd0"] + pn["k_induced"] * cl * cl + 1.2 * sin_e * sin_e
    half_rho_s_v = 0.5 * rho * pn["area"] * speed
    f_chord = half_rho_s_v * (cl * w - cd * u)
    f_normal = half_rho_s_v * (-cl * u - cd * w)
    f_each = f_chord[:, None] * pn["chord"] + f_normal[:, None] * pn["normal"]
    return jnp.sum(f_each, axis=0), jnp.sum(jnp.cross(pn["pos"], f_each), axis=0)


def fuselage_force(p: VehicleParams, v_air: jnp.ndarray, rho) -> jnp.ndarray:
    """Quadratic drag of the fuselage, one drag area per body axis (no moments)."""
    speed = jnp.sqrt(jnp.sum(v_air * v_air) + _EPS_V2)
    return -0.5 * rho * speed * p.fuselage_cda_m2 * v_air


def gear_loads(p: VehicleParams, pos_ned, vel_body, omega, dcm):
    """Spring-damper normal force and smoothed Coulomb friction at the four gear points (body force, moment)."""
    r = p.gear_pos_m
    pt_down = pos_ned[2] + r @ dcm[2]
    v_pt_ned = (vel_body[None, :] + jnp.cross(omega[None, :], r)) @ dcm.T
    normal = jnp.where(pt_down > 0.0, jnp.maximum(p.gear_k * pt_down + p.gear_c * v_pt_ned[:, 2], 0.0), 0.0)
    v_t = v_pt_ned[:, :2]
    slip = jnp.sqrt(jnp.sum(v_t * v_t, axis=1) + p.gear_slip_m_s**2)
    f_t = -(p.gear_mu * normal / slip)[:, None] * v_t
    f_ned = jnp.concatenate([f_t, -normal[:, None]], axis=1)
    f_body = f_ned @ dcm
    return jnp.sum(f_body, axis=0), jnp.sum(jnp.cross(r, f_body), axis=0)


def total_loads(p: VehicleParams, pos_ned, vel_body, quat, omega, rotor, surface, wind_ned):
    """Sum of all non-gravity forces and moments (body frame) -> (force_n, moment_nm)."""
    dcm = quat_to_dcm(quat)
    v_air = vel_body - dcm.T @ wind_ned
    rho = isa_density(p.home_alt_m - pos_ned[2])
    f_r, m_r = rotor_loads(p, v_air, omega, rotor, rho)
    f_a, m_a = panel_loads(p, v_air, omega, surface, rho)
    f_g, m_g = gear_loads(p, pos_ned, vel_body, omega, dcm)
    return f_r + f_a + f_g + fuselage_force(p, v_air, rho), m_r + m_a + m_g
