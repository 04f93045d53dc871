# A sweep of the described rear-wheel-drive car (config/drivetrain_rwd.yaml), for
# `drivetrain-sim sweep config/sweep_rwd.yaml --out sweep_rwd.parquet` (docs/sweep.md):
# the propeller shaft's and the dual-mass flywheel's stiffness, element quantities
# named after their elements, over the tip-in/tip-out of config/scenario_tipin.yaml.
# 3 x 3 = 9 designs x 1 drive = 9 runs of 10 s each.
parameters:
  model: {file: drivetrain_rwd.yaml}       # relative to this file
  load: {final_drive_ratio: 1.0, wheel_radius: 0.31}   # the final drive is in the chain
  initial: {speed: 100.0}                  # rad/s at the crank
axes:
  propshaft.stiffness: [6000.0, 12000.0, 24000.0]               # N*m/rad
  dual_mass_flywheel.stiffness: {grid: [300.0, 900.0], count: 3}  # N*m/rad
drives: [scenario_tipin.yaml]
# Peak |torque| of named springs (N*m), the flywheel spring's largest twist (rad) and the
# engine's lowest speed (rad/s); sweep.metrics.chain_metrics lists them all.
metrics: [propshaft.torque_max, half_shaft_left.torque_max, dual_mass_flywheel.twist_max,
          engine_speed_min]
