# The node's built-in car (the paper's GAZ three-mass chain, engine order 2)
# as a drivetrain description (docs/model.md, "Described drivetrains").
# SI units; the paper reduces every quantity to the propeller shaft.
inertias:
  - {name: engine, inertia: 0.03}       # J1: engine + gearbox, kg*m^2
  - {name: vehicle, inertia: 15.5}      # J2: vehicle, kg*m^2
couplings:
  - {name: shaft, between: [engine, vehicle], stiffness: 1160.0, damping: 0.35}
absorbers:
  - {name: absorber, on: engine, stiffness: 200.0, inertia: 0.005, damping: 0.05}
excitation:
  orders:
    - {name: excitation, order: 2.0, amplitude: 50.0}   # MB, N*m
