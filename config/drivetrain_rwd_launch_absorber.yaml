# The launch car of drivetrain_rwd_launch.yaml with a spring absorber of the paper's
# kind (a disc on a spring-damper) on the crank, for `make run`'s demo and the shipped
# run-up (config/scenario_runup.yaml). It is tuned to 163.4 rad/s (26 Hz): the wheels'
# mode against the half-shafts with the clutch stuck in first gear, which engine order 2
# meets at 780 rpm, at idle, where the launch runs through it. The car's dual-mass
# flywheel keeps every firing order above idle away from the driveline (docs/model.md),
# so this is the only order resonance of a run-up in first gear. Everything else is the
# launch car's (docs/model.md, "Clutch, backlash, gearbox", for the numbers).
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
  # 0.01 kg*m^2 on 267 N*m/rad: sqrt(267 / 0.01) = 163.4 rad/s
  - {name: absorber, on: engine, stiffness: 267.0, inertia: 0.01, damping: 0.1}
excitation:
  orders:          # amplitude + per_mean_torque * Mg, N*m, at the crank
    - {order: 2.0, amplitude: 20.0, per_mean_torque: 1.1}    # firing order
    - {order: 4.0, amplitude: 5.0, per_mean_torque: 0.35}
    - {order: 6.0, amplitude: 2.0, per_mean_torque: 0.12}
    - {order: 1.0, amplitude: 0.0, per_mean_torque: 0.03}    # cylinder-to-cylinder spread
engine: engine
load: vehicle      # the road load at wheel speed: set load.final_drive_ratio 1
