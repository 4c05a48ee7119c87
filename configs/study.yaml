# Bayesian optimisation of the detector's augmentation (bo_service). Every field: see bo_service/config.py.
# A study directory stores these settings when it is created; a resumed study keeps them.
seed: 0
conditions: [day]
objective: landing          # landing | synthetic
aggregate: mean             # mean | worst over conditions (worst = the robust model)
bounds:                     # decision variables (YOLO 'scale' and 'hsv_v' gains), passed to train as --<name>
  scale: [0.0, 1.0]
  brightness: [0.0, 1.0]
init_points: 5
iterations: 30
kappa: 2.576
trials: 10                  # landing trials per condition per evaluation
workers: 1                  # concurrent jobs = suggestions per batch (fixed per study)
executor: local             # local | ray
ray_address: null           # null: a private local Ray
max_wall_time_s: null
baseline: true              # evaluate the base model too (table baseline vs best)
baseline_params: {scale: 0.0, brightness: 0.0}   # synthetic objective only
stop:
  acq_gain_eps: 0.005       # max UCB - best posterior mean at an observed point
  success_threshold: 1.0
acquisition:
  min_separation: 0.05      # no suggestion within 0.05 (unit box) of an evaluated point: with one training
                            # seed and the same starts every evaluation, a re-evaluation repeats itself
  from_index: 0
  candidates: 4096
gp:
  length_scale: 0.3
  length_scale_min: 0.05
  length_scale_max: 5.0
  amplitude_min: 0.01      # signal variance bounds, relative to the variance of the targets
  amplitude_max: 10.0
  nu: 2.5
  noise_var_min: 1.0e-4
  n_restarts: 5
landing:
  data: data/synth
  init_model: models/helipad.pt
  command: ["{python}", "-m", "groundstation"]
  train_extra_args: ["--no-progress"]        # e.g. add "--epochs", "3"
  campaign_extra_args: ["--no-progress"]     # e.g. add "--workers", "2"
  step_timeout_s: 7200.0
synthetic:
  optimum: {scale: 0.77, brightness: 0.66}
  width: 0.25
  floor: 0.1
  peak: {day: 0.9, night: 0.8, rain: 0.7}
  noise: none               # none | binomial
  delay_s: 0.0
analysis:
  region_threshold: 0.6
  grid_n: 41
