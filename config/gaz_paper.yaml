# The paper's GAZ passenger car, as in its Figure 4 program (docs/model.md).
# Units are SI; every quantity is reduced to the propeller shaft.
# Free-running: the mean engine torque Mg equals the resistance Mc, the
# shaft turns steadily at w = 196 rad/s, and the engine torque's periodic
# part A*cos(w*t) has the fixed frequency w (excitation.order = 0).
/**:                     # any node name and namespace (-r __ns:=/rig1 too)
  ros__parameters:
    engine:
      inertia: 0.03          # J1 = m, kg*m^2
      mean_torque: 200.0     # Mg = p, N*m
    vehicle:
      inertia: 15.5          # J2 = q, kg*m^2
    shaft:
      stiffness: 1160.0      # C = c, N*m/rad
      damping: 0.0           # d: none in the paper (its assumption b)
    absorber:
      enabled: true
      stiffness: 200.0       # Cn = k, N*m/rad
      inertia: 0.005         # Jn = r, kg*m^2 (the text's 5e-2 is an erratum)
      damping: 0.0           # dn: none in the paper
    excitation:
      amplitude: 50.0        # MB = A, N*m
      frequency: 196.0       # w, rad/s
      order: 0.0             # fixed frequency, as in the paper
    load:
      model: constant        # the paper's resistance: a constant Mc
      torque: 200.0          # Mc = Mg: free-running
    initial:
      speed: 196.0           # steady shaft speed, rad/s
