# A tip-in and tip-out for `drivetrain-sim simulate` and sweeps: the built-in car at
# initial.speed = 60 rad/s cruises at light throttle, the pedal goes to 0.9 in 0.1 s
# at 2 s, back to 0.2 at 6 s; the step torque rings the shaft mode.
duration: 10.0
interpolation: linear
parameters:
  absorber:
    enabled: true
points:
  - {time: 0.0, throttle: 0.25}
  - {time: 2.0, throttle: 0.25}
  - {time: 2.1, throttle: 0.9}
  - {time: 6.0, throttle: 0.9}
  - {time: 6.1, throttle: 0.2}
  - {time: 10.0, throttle: 0.2}
