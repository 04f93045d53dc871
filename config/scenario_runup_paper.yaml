# The paper's direct-gear throttle run-up through the resonance (`drivetrain-sim demo
# --paper` drives the same ramp live), for `drivetrain-sim simulate`.
# The built-in car (engine order 2, road load) starts at initial.speed = 60 rad/s
# (about 18 km/h) and the pedal goes from 0.3 to 0.8 over 20 s: the car passes the
# shaft resonance near 29 km/h (24 and 36 km/h with the absorber).
duration: 20.0            # s of simulated time
interpolation: linear     # between points; 'step' holds each point until the next
parameters:               # optional: node parameters for this drive (--set overrides them)
  absorber:
    enabled: true
points:                   # time in s, throttle 0..1 (or torque in N*m, in every point)
  - {time: 0.0, throttle: 0.3}
  - {time: 20.0, throttle: 0.8}
