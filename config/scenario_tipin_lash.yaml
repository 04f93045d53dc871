# A tip-in and tip-out through the backlash for `drivetrain-sim simulate`, on the
# rear-wheel-drive car with its clutch and backlash (config/drivetrain_rwd_launch.yaml):
# rolling in second gear at 150 rad/s (about 23 km/h), the engine dragging (-15 N*m,
# its friction and pumping on a closed throttle: the engine map has no drag, so the
# points are torques), the flanks of the final drive and the half-shafts' splines on
# their coast side; the torque goes to 150 N*m in 0.05 s at 1 s: the shafts cross their
# lash and strike the drive side (the clunk), then ring in the shuffle mode; back to
# -15 N*m at 3.5 s: they cross back.
duration: 6.0
interpolation: linear
parameters:
  model: {file: config/drivetrain_rwd_launch.yaml}
  clutch: {engagement: 1.0}
  gearbox: {gear: 2}
  engine: {idle_speed: 84.0, stall_speed: 50.0}
  initial: {speed: 150.0}
  load: {model: road, final_drive_ratio: 1.0, wheel_radius: 0.31, vehicle_mass: 1450.0}
points:                   # engine mean torque, N*m
  - {time: 0.0, torque: -15.0}
  - {time: 1.0, torque: -15.0}
  - {time: 1.05, torque: 150.0}
  - {time: 3.5, torque: 150.0}
  - {time: 3.55, torque: -15.0}
  - {time: 6.0, torque: -15.0}
