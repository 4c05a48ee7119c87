# The paper's experiment (python -m bo_service experiment). Every field: see bo_service/experiment_config.py.
# An experiment directory stores these settings when it is created; a resumed one refuses changes except
# executor, ray_address and max_wall_time_s.
conditions: [day, night, night_rain]
day_condition: day          # the day-only optimum is read from this condition's GP posterior
objective: landing          # landing | synthetic (the BO service's test objective)
model: models/helipad.pt    # the shipped detector: the baseline, and the base every evaluation fine-tunes
data: out/data/synth_n500_s0 # training data (make experiment: dataset synth --n 500 --seed 0); never SITL frames
validation_seed: 1000003    # baseline and validation campaigns (paired: same starts, same sim seeds)
validation_trials: 50       # per condition
study_seed: 0               # the BO study's campaigns and training; must differ from validation_seed
study_trials: 10            # per condition per evaluation (the paper's 10)
init_points: 5
iterations: 30
kappa: 2.576
bounds:
  scale: [0.0, 1.0]
  brightness: [0.0, 1.0]
stop:
  acq_gain_eps: 0.005       # max UCB - best posterior mean at an observed point
  success_threshold: 1.0    # an evaluation at 100 % in every condition stops the study
acquisition:
  min_separation: 0.05      # no suggestion within 0.05 (unit box) of an evaluated point: with one training
                            # seed and the same starts every evaluation, a re-evaluation repeats itself
  from_index: 0
  candidates: 4096
analysis:
  region_threshold: 0.6     # the shared region: every condition's posterior mean above this
  grid_n: 41
command: ["{python}", "-m", "groundstation"]
# Every fine-tune also draws the night-weather sensor effects (groundstation/perception/sensor_augment.py;
# fixed, not searched: the study stays the paper's 2-D one) for 12 epochs (docs/experiment.md).
train_extra_args: ["--no-progress", "--epochs", "12", "--rain", "1", "--low-light", "1", "--noise", "0.5", "--haze", "1", "--blur", "0.3"]
campaign_extra_args: ["--no-progress", "--resume"]
step_timeout_s: 14400.0
executor: local             # local | ray (jobs as Ray tasks; repo and experiment folder at the same path on every node)
ray_address: null
max_wall_time_s: null
