# The launch car of drivetrain_rwd_launch.yaml with the pendulum absorber of
# drivetrain_rwd_pendulum.yaml: the rear-wheel-drive car with a dry
# clutch between the flywheel and the gearbox's input shaft, a five-speed gearbox
# in first, and backlash in the final drive's propeller shaft flank and in the
# half-shafts' splines (docs/model.md, "Clutch, backlash, gearbox", for the numbers).
# The clutch starts released (engagement 0): the car at rest, the engine idling.
# With the centrifugal pendulum absorber of drivetrain_rwd_pendulum.yaml on the
# secondary flywheel (the clutch's engine side), tuned to the firing order 2.
inertias:
  - {name: engine, inertia: 0.14}          # crankshaft + primary flywheel, kg*m^2
  - {name: flywheel, inertia: 0.10}        # secondary flywheel + clutch cover
  - {name: gearbox_in, inertia: 0.006}     # clutch disc, input shaft and its gears
  - {name: gearbox_out, inertia: 0.010}    # output shaft and its gears
  - {name: pinion, inertia: 0.004}         # propeller shaft's rear half, pinion
  - {name: differential, inertia: 0.06}    # crown wheel and carrier
  - {name: wheel_left, inertia: 1.2}       # wheel, tyre, brake disc
  - {name: wheel_right, inertia: 1.2}
  - {name: vehicle, inertia: 139.0}        # 1450 kg at r = 0.31 m: m*r^2
couplings:
  - {name: dual_mass_flywheel, between: [engine, flywheel], stiffness: 600.0, damping: 2.0}
  # Coulomb friction, static 1.25 x kinetic. A table of mu over slip speed
  # (slip_speeds: [0.0, 20.0, 100.0], friction: [1.0, 0.92, 0.85]) is allowed: the
  # slipping clutch then steps in Python, about 10x slower (docs/model.md).
  - {name: clutch, kind: clutch, between: [flywheel, gearbox_in], capacity: 280.0,
     peak: 1.25, engagement: 0.0}
  - {name: gearbox, kind: gearbox, between: [gearbox_in, gearbox_out],
     ratios: [3.6, 2.1, 1.36, 1.0, 0.82], gear: 1}
  - {name: propshaft, between: [gearbox_out, pinion], stiffness: 12000.0, damping: 1.0,
     lash: 0.004}                          # final drive flank play at the pinion, rad
  - {name: final_drive, kind: gear, between: [pinion, differential], ratio: 3.9}
  - {name: half_shaft_left, between: [differential, wheel_left], stiffness: 7000.0,
     damping: 2.0, lash: 0.002}            # spline play
  - {name: half_shaft_right, between: [differential, wheel_right], stiffness: 7000.0,
     damping: 2.0, lash: 0.002}
  - {name: tyre_left, between: [wheel_left, vehicle], stiffness: 25000.0, damping: 40.0}
  - {name: tyre_right, between: [wheel_right, vehicle], stiffness: 25000.0, damping: 40.0}
absorbers:
  # 1 kg of pendulums at pivot radius R = order^2 * length = 0.08 m, travel +-0.8 rad.
  - {name: pendulum, kind: pendulum_absorber, on: flywheel, order: 2.0, mass: 1.0,
     length: 0.02, damping: 0.002, travel: 0.8}
excitation:
  orders:          # amplitude + per_mean_torque * Mg, N*m, at the crank
    - {order: 2.0, amplitude: 20.0, per_mean_torque: 1.1}    # firing order
    - {order: 4.0, amplitude: 5.0, per_mean_torque: 0.35}
    - {order: 6.0, amplitude: 2.0, per_mean_torque: 0.12}
    - {order: 1.0, amplitude: 0.0, per_mean_torque: 0.03}    # cylinder-to-cylinder spread
engine: engine
load: vehicle      # the road load at wheel speed: set load.final_drive_ratio 1
