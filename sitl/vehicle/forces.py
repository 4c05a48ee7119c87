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

Performance note: per-rotor, per-panel and per-gear-point quantities are (k,) arrays, and moving
between [v, omega] and them goes through constant matrices precomputed in params.py (``*_in``/``*_out``):
batched under vmap these are plain products with constants plus elementwise ops, which ran 2-4x faster
on CPU than (k, 3) arrays with cross products and size-3 reductions. (Unrolling everything into
per-vehicle scalars was no faster batched and made XLA compile times explode, for jax.grad above all.)
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from sitl.vehicle.params import CP_POLY, CT_POLY, J_RANGE, VehicleParams

_EPS_V2 = 1e-4  # m^2/s^2, keeps sqrt differentiable at rest
_N_MIN = 0.5  # rev/s, floor of n in J = V/(nD); thrust still scales with n^2 -> 0


def mat_vec(m, v):
    """``m @ v`` as multiply-and-sum: under vmap this fuses, where a tiny batched dot is slow on CPU."""
    return jnp.sum(m * v[..., None, :], axis=-1)


def mat_t_vec(m, v):
    """``m.T @ v`` as multiply-and-sum (see ``mat_vec``)."""
    return jnp.sum(m * v[..., :, None], axis=-2)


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


def _cos_sin_small(x):
    """cos and sin by their Taylor series (|x| < 0.7 rad here: error < 2e-4), cheaper than libm when batched."""
    x2 = x * x
    return 1.0 - x2 * (0.5 - x2 / 24.0), x * (1.0 - x2 * (1.0 / 6.0 - x2 / 120.0))


def rotor_loads(p: VehicleParams, v_air: jnp.ndarray, omega: jnp.ndarray, rotor: jnp.ndarray, rho):
    """Total force and moment of the 9 rotors given air-relative body velocity and rotor speeds (rad/s)."""
    v_axial = jnp.concatenate([v_air, omega]) @ p.rotor_in
    n = jnp.maximum(rotor, 0.0) / (2 * jnp.pi)
    d = p.rotor_diameter_m
    adv = jnp.clip(v_axial / (jnp.maximum(n, _N_MIN) * d), *J_RANGE)
    ct = (CT_POLY[0] * adv + CT_POLY[1]) * adv + CT_POLY[2]
    cp = (CP_POLY[0] * adv + CP_POLY[1]) * adv + CP_POLY[2]
    rho_n2 = rho * n * n
    thrust = ct * rho_n2 * d**4
    reaction = -p.rotor_spin * cp / (2 * jnp.pi) * rho_n2 * d**5  # torque on the body, along the axis
    loads = jnp.concatenate([thrust, reaction]) @ p.rotor_out
    return loads[:3], loads[3:]


def panel_loads(p: VehicleParams, v_air: jnp.ndarray, omega: jnp.ndarray, surface: jnp.ndarray, rho):
    """Force and moment of the five lifting panels (wing halves, tail halves, fin) with their surfaces."""
    pn = p.panel
    flow = jnp.concatenate([v_air, omega]) @ p.panel_in
    u, w = flow[:5], flow[5:]
    inv_speed = jax.lax.rsqrt(u * u + w * w + _EPS_V2)
    sin_a, cos_a = w * inv_speed, u * inv_speed
    cos_s, sin_s = _cos_sin_small(pn["incidence"] + pn["tau"] * surface)
    sin_e = sin_a * cos_s + cos_a * sin_s
    cos_e = cos_a * cos_s - sin_a * sin_s
    cl = pn["cl_max"] * jnp.tanh(pn["cla"] / pn["cl_max"] * sin_e * cos_e)
    cd = pn["cd0"] + pn["k_induced"] * cl * cl + 1.2 * sin_e * sin_e
    half_rho_s_v = (0.5 * pn["area"]) * rho / inv_speed
    f_c = half_rho_s_v * (cl * w - cd * u)
    f_n = half_rho_s_v * (-cl * u - cd * w)
    loads = jnp.concatenate([f_c, f_n]) @ p.panel_out
    return loads[:3], loads[3:]


def fuselage_force(p: VehicleParams, v_air: jnp.ndarray, rho) -> jnp.ndarray:
    """Quadratic drag of the fuselage, one drag area per body axis (no moments)."""
    speed = jnp.sqrt(jnp.sum(v_air * v_air) + _EPS_V2)
    return -0.5 * rho * speed * p.fuselage_cda_m2 * v_air


def gear_loads(p: VehicleParams, pos_ned, vel_body, omega, dcm):
    """Spring-damper normal force and smoothed Coulomb friction at the four gear points (body force, moment)."""
    pt_down = pos_ned[2] + dcm[2] @ p.gear_pos_m.T
    vb = jnp.concatenate([vel_body, omega]) @ p.gear_in
    bx, by, bz = vb[0:4], vb[4:8], vb[8:12]
    v_n = dcm[0, 0] * bx + dcm[0, 1] * by + dcm[0, 2] * bz
    v_e = dcm[1, 0] * bx + dcm[1, 1] * by + dcm[1, 2] * bz
    v_d = dcm[2, 0] * bx + dcm[2, 1] * by + dcm[2, 2] * bz
    normal = jnp.where(pt_down > 0.0, jnp.maximum(p.gear_k * pt_down + p.gear_c * v_d, 0.0), 0.0)
    fric = -p.gear_mu * normal * jax.lax.rsqrt(v_n * v_n + v_e * v_e + p.gear_slip_m_s**2)
    f_n, f_e, f_d = fric * v_n, fric * v_e, -normal
    f_body = jnp.concatenate(
        [
            dcm[0, 0] * f_n + dcm[1, 0] * f_e + dcm[2, 0] * f_d,
            dcm[0, 1] * f_n + dcm[1, 1] * f_e + dcm[2, 1] * f_d,
            dcm[0, 2] * f_n + dcm[1, 2] * f_e + dcm[2, 2] * f_d,
        ]
    )
    loads = f_body @ p.gear_out
    return loads[:3], loads[3:]


def total_loads(p: VehicleParams, pos_ned, vel_body, quat, omega, rotor, surface, wind_ned):
    """Sum of all non-gravity forces and moments (body frame) -> (force_n, moment_nm)."""
    dcm = quat_to_dcm(quat)
    v_air = vel_body - mat_t_vec(dcm, wind_ned)
    rho = isa_density(p.home_alt_m - pos_ned[2])
    f_r, m_r = rotor_loads(p, v_air, omega, rotor, rho)
    f_a, m_a = panel_loads(p, v_air, omega, surface, rho)
    f_g, m_g = gear_loads(p, pos_ned, vel_body, omega, dcm)
    return f_r + f_a + f_g + fuselage_force(p, v_air, rho), m_r + m_a + m_g
