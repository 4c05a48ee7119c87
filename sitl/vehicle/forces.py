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

Array layout: every quantity is component-first, ``(k, *batch)``: a body vector is ``(3,)`` for one
vehicle and ``(3, n)`` for n vehicles laid out batch-last, per-rotor quantities ``(9, *batch)``, a rotation
``(3, 3, *batch)``. The same functions therefore run one vehicle (as the SITL and ``jax.grad`` do), a
batch-last array of vehicles (the fast batched path: every elementwise op runs over n contiguous values,
every constant map is one ``(k, m) x (m, n)`` product) and also work under ``jax.vmap``. Moving between
[v, omega] and the per-point quantities goes through constant matrices precomputed in params.py
(``*_in``/``*_out``). On the 2-core CPU the batch-last layout ran the 1000-vehicle step 2.4x faster than
``jax.vmap`` of the same functions, where XLA loops over (1000, 3)-shaped arrays with a minor axis of 3.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from sitl.vehicle.params import CP_POLY, CT_POLY, J_RANGE, VehicleParams

_EPS_V2 = 1e-4  # m^2/s^2, keeps sqrt differentiable at rest
_N_MIN = 0.5  # rev/s, floor of n in J = V/(nD); thrust still scales with n^2 -> 0


def per(c, like):
    """Constant ``c`` of shape ``(k,)`` (or ``(k, m)``) broadcastable against ``like`` of ``(k, *batch)``."""
    c = jnp.asarray(c, dtype=jnp.float32)
    return jnp.reshape(c, c.shape + (1,) * (jnp.ndim(like) - 1))


def lin(m, v):
    """Constant linear map ``m`` (k, j) applied to ``v`` (j, *batch) -> (k, *batch)."""
    return jnp.tensordot(jnp.asarray(m, dtype=jnp.float32), v, axes=1)


def sum0(a):
    """Sum over the (small, static) leading axis as explicit adds: elementwise, so XLA fuses it with its
    neighbours, where a reduce over a component axis ran as a separate, slow kernel on CPU."""
    out = a[0]
    for i in range(1, a.shape[0]):
        out = out + a[i]
    return out


def mat_vec(m, v):
    """``m @ v`` for ``m`` (3, 3, *batch) or a constant (3, 3) and ``v`` (3, *batch)."""
    if jnp.ndim(m) == 2:
        return lin(m, v)
    return sum0(jnp.moveaxis(m, 1, 0) * v[:, None])


def mat_t_vec(m, v):
    """``m.T @ v`` for ``m`` (3, 3, *batch) and ``v`` (3, *batch)."""
    return sum0(m * v[:, None])


def cross(a, b):
    """Cross product of (3, *batch) vectors."""
    return jnp.stack([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]])


def quat_to_dcm(q: jnp.ndarray) -> jnp.ndarray:
    """Body-to-NED rotation matrix (3, 3, *batch) of a unit quaternion (w, x, y, z) of shape (4, *batch)."""
    w, x, y, z = q[0], q[1], q[2], q[3]
    return jnp.stack(
        [
            jnp.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)]),
            jnp.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)]),
            jnp.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]),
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
    v_axial = lin(p.rotor_in.T, jnp.concatenate([v_air, omega]))
    n = jnp.maximum(rotor, 0.0) / (2 * jnp.pi)
    d = per(p.rotor_diameter_m, rotor)
    adv = jnp.clip(v_axial / (jnp.maximum(n, _N_MIN) * d), *J_RANGE)
    ct = (CT_POLY[0] * adv + CT_POLY[1]) * adv + CT_POLY[2]
    cp = (CP_POLY[0] * adv + CP_POLY[1]) * adv + CP_POLY[2]
    rho_n2 = rho * n * n
    d2 = d * d
    thrust = ct * rho_n2 * (d2 * d2)
    reaction = per(-p.rotor_spin / (2 * jnp.pi), rotor) * cp * rho_n2 * (d2 * d2 * d)  # torque along the axis
    loads = lin(p.rotor_out.T, jnp.concatenate([thrust, reaction]))
    return loads[:3], loads[3:]


def panel_loads(p: VehicleParams, v_air: jnp.ndarray, omega: jnp.ndarray, surface: jnp.ndarray, rho):
    """Force and moment of the five lifting panels (wing halves, tail halves, fin) with their surfaces."""
    pn = {k: per(v, surface) for k, v in p.panel.items() if k not in ("pos", "chord", "normal")}
    flow = lin(p.panel_in.T, jnp.concatenate([v_air, omega]))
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
    loads = lin(p.panel_out.T, jnp.concatenate([f_c, f_n]))
    return loads[:3], loads[3:]


def fuselage_force(p: VehicleParams, v_air: jnp.ndarray, rho) -> jnp.ndarray:
    """Quadratic drag of the fuselage, one drag area per body axis (no moments)."""
    speed = jnp.sqrt(sum0(v_air * v_air) + _EPS_V2)
    return (-0.5 * rho * speed) * per(p.fuselage_cda_m2, v_air) * v_air


def gear_loads(p: VehicleParams, pos_ned, vel_body, omega, dcm):
    """Spring-damper normal force and smoothed Coulomb friction at the four gear points (body force, moment)."""
    pt_down = pos_ned[2] + lin(p.gear_pos_m, dcm[2])  # (4, *batch) down of each gear point
    vb = lin(p.gear_in.T, jnp.concatenate([vel_body, omega]))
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
    loads = lin(p.gear_out.T, f_body)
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
