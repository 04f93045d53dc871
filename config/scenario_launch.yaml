# A launch from standstill for `drivetrain-sim simulate` (and `make run`'s demo), on the
# rear-wheel-drive car with its clutch, five-speed gearbox and backlash:
#   drivetrain-sim simulate config/scenario_launch.yaml
# The engine idles (its idle governor at 84 rad/s, 800 rpm), the car stands in first
# gear with the clutch released (pedal down); the driver lets the clutch in over 1.5 s
# while opening the throttle, the clutch slips, sticks, and the car runs up in first
# through the drivetrain's shuffle resonance; a change to second at 6 s (clutch down,
# throttle off, 0.3 s) and on. The engine never falls below its stall speed nor turns
# backwards (test/ros/test_launch_scenario.py checks it in the recording).
duration: 10.0
interpolation: linear
parameters:
  model: {file: config/drivetrain_rwd_launch.yaml}
  engine: {idle_speed: 84.0, stall_speed: 50.0}
  initial: {speed: 84.0}
  load: {model: road, final_drive_ratio: 1.0, wheel_radius: 0.31, vehicle_mass: 1450.0}
points:                   # throttle 0..1, clutch engagement 0 (down) .. 1 (up), gear
  - {time: 0.0, throttle: 0.0, clutch: 0.0, gear: 1}
  - {time: 0.5, throttle: 0.0, clutch: 0.0, gear: 1}
  - {time: 0.8, throttle: 0.35, clutch: 0.0, gear: 1}
  - {time: 1.6, throttle: 0.4, clutch: 0.3, gear: 1}
  - {time: 2.5, throttle: 0.45, clutch: 1.0, gear: 1}
  - {time: 5.9, throttle: 0.6, clutch: 1.0, gear: 1}
  - {time: 6.0, throttle: 0.0, clutch: 0.0, gear: 1}
  - {time: 6.1, throttle: 0.0, clutch: 0.0, gear: 2}
  - {time: 6.3, throttle: 0.2, clutch: 0.0, gear: 2}
  - {time: 6.9, throttle: 0.5, clutch: 1.0, gear: 2}
  - {time: 10.0, throttle: 0.7, clutch: 1.0, gear: 2}
