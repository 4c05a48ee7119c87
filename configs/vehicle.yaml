# GUAM Lift+Cruise vehicle model and baseline controller (sitl/vehicle/config.py has bounds and units).
# GUAM's airframe figures are fixed in sitl/vehicle/params.py; only tunables live here.
dt_s: 0.005                      # physics + controller step, s (200 Hz)
integrator: rk4                  # rk4 | rk2 (Heun: half the cost, for batched analyses)
home_altitude_msl_m: 0.0         # ISA altitude of the local origin, m
actuators:
  rotor_time_constant_s: 0.08    # first-order rotor-speed lag, s
  rotor_speed_max_rad_s: 350.0
  surface_bandwidth_rad_s: 20.0
  surface_rate_max_rad_s: 100.0
  surface_max_rad: 0.5236        # 30 deg
gear:                            # four spring-damper contact points with smoothed Coulomb friction
  height_m: 1.2                  # below the CG
  half_track_m: 1.2
  half_base_m: 1.8
  stiffness_n_m: 300000.0        # per point
  damping_n_s_m: 20000.0         # per point
  friction_coeff: 0.6
  friction_slip_m_s: 0.1
  penetration_tolerance_m: 0.1
wind:
  steady_ned_m_s: [0.0, 0.0, 0.0]
  turbulence_sigma_m_s: 0.0      # Dryden vertical intensity; 0 = off
  min_length_scale_m: 10.0
limits:
  horizontal_speed_max_m_s: 40.0
  climb_speed_max_m_s: 4.0
  descent_speed_max_m_s: 3.0
  horizontal_accel_max_m_s2: 3.0   # PX4 MPC_ACC_HOR default
  vertical_accel_max_m_s2: 2.0
  tilt_max_rad: 0.35
  position_gain_1_s: 0.8
  yaw_rate_max_rad_s: 0.5
controller:                      # LQR weights and the gain-schedule grid
  schedule_speeds_m_s: [0.0, 5.0, 10.0, 15.0, 20.0, 25.0, 30.0, 35.0, 40.0]
  schedule_climb_m_s: [-3.0, 0.0, 3.0]
  q_velocity: [1.0, 1.0, 4.0]
  q_rate: [4.0, 4.0, 4.0]
  q_attitude: [20.0, 20.0, 10.0]
  q_integral: [0.01, 0.01, 1.0, 1.0]
  r_rotor: 0.0001
  r_pusher: 0.0001
  r_surface: 1.0
  integrator_limit: 20.0
