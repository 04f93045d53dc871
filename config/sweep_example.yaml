# An example sweep for `drivetrain-sim sweep config/sweep_example.yaml --out sweep.parquet`
# (docs/sweep.md): the absorber's stiffness on a grid around the paper's 200 N*m/rad,
# with and without more damping, times a seeded space-filling sample of its inertia,
# over the throttle run-up of config/scenario_runup_paper.yaml and a tip-in/tip-out.
# 3 x 2 x 4 = 24 designs x 2 drives = 48 runs, about 10 s on this project's 2 cores.
parameters:                  # every run: the absorber on the flywheel
  absorber.enabled: true
axes:
  absorber.stiffness: {grid: [150.0, 250.0], count: 3}    # N*m/rad, linear grid
  absorber.damping: [0.05, 0.2]                           # N*m*s/rad, explicit values
  absorber.inertia: {sample: [0.004, 0.006]}              # kg*m^2, drawn by `sample`
sample: {method: sobol, count: 4, seed: 15}
drives:                      # relative to this file; globs allowed (recordings/*.mcap)
  - scenario_runup_paper.yaml
  - scenario_tipin.yaml
metrics: [shaft_torque_max, shaft_torque_rms, dynamic_factor, fluctuation_max,
          speed_at_fluctuation_max, absorber_twist_max]
