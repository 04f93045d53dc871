# The rear-wheel-drive car of drivetrain_rwd.yaml with a centrifugal pendulum absorber on
# its secondary flywheel, tuned to the four-cylinder's firing order 2 (docs/model.md,
# "The pendulum absorber", for its equations and the reasoning behind its numbers).
# Physical values: each shaft's stiffness is its own, on its side of the gears.
inertias:
  - {name: engine, inertia: 0.14}          # crankshaft + primary flywheel, kg*m^2
  - {name: flywheel, inertia: 0.10}        # secondary flywheel + clutch cover and disc
  - {name: gearbox_in, inertia: 0.006}     # input shaft and its gears
  - {name: gearbox_out, inertia: 0.010}    # output shaft and its gears
  - {name: pinion, inertia: 0.004}         # propeller shaft's rear half, pinion
  - {name: differential, inertia: 0.06}    # crown wheel and carrier
  - {name: wheel_left, inertia: 1.2}       # wheel, tyre, brake disc
  - {name: wheel_right, inertia: 1.2}
  - {name: vehicle, inertia: 139.0}        # 1450 kg at r = 0.31 m: m*r^2
couplings:
  - {name: dual_mass_flywheel, between: [engine, flywheel], stiffness: 600.0, damping: 2.0}
  - {name: input_shaft, between: [flywheel, gearbox_in], stiffness: 8000.0, damping: 0.5}
  - {name: gearbox, kind: gear, between: [gearbox_in, gearbox_out], ratio: 1.36}
  - {name: propshaft, between: [gearbox_out, pinion], stiffness: 12000.0, damping: 1.0}
  - {name: final_drive, kind: gear, between: [pinion, differential], ratio: 3.9}
  - {name: half_shaft_left, between: [differential, wheel_left], stiffness: 7000.0,
     damping: 2.0}
  - {name: half_shaft_right, between: [differential, wheel_right], stiffness: 7000.0,
     damping: 2.0}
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
