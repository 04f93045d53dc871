# The shipped run-up, a launch from standstill (what `make run`'s demo drives, live), for
# `drivetrain-sim simulate`: the launch car with its spring absorber on the crank
# (config/drivetrain_rwd_launch_absorber.yaml; --set model.file=config/drivetrain_rwd_launch.yaml
# for the car without it). The engine idles (its idle governor at 84 rad/s, 800 rpm, the
# stall speed 50 rad/s), the car stands in first gear with the clutch released; from 0.8 s
# the driver opens the throttle and lets the clutch in over 2.2 s, the clutch slips and
# sticks, and the car runs up in first gear through the order-2 resonance at idle and the
# shuffle to about 40 km/h. The engine never falls below its stall speed nor turns
# backwards (test/cli/test_demo_launch.py checks it in the demo's recordings).
# The paper's direct-gear run-up is config/scenario_runup_paper.yaml (`demo --paper`).
duration: 8.0             # s of simulated time
interpolation: linear     # between points; the gear is held from each point to the next
parameters:
  model: {file: config/drivetrain_rwd_launch_absorber.yaml}
  engine: {idle_speed: 84.0, stall_speed: 50.0}
  initial: {speed: 84.0}
  load: {model: road, final_drive_ratio: 1.0, wheel_radius: 0.31, vehicle_mass: 1450.0}
points:                   # throttle 0..1, clutch engagement 0 (down) .. 1 (up), gear
  - {time: 0.0, throttle: 0.0, clutch: 0.0, gear: 1}
  - {time: 0.5, throttle: 0.0, clutch: 0.0, gear: 1}
  - {time: 0.8, throttle: 0.35, clutch: 0.0, gear: 1}
  - {time: 3.0, throttle: 0.4, clutch: 1.0, gear: 1}
  - {time: 8.0, throttle: 0.5, clutch: 1.0, gear: 1}
