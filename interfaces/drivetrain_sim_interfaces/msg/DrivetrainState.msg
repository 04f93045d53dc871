# The drivetrain's whole state at one publish cycle, and the inputs in effect.
# Published on drivetrain/state every cycle, stamped as that cycle's
# drivetrain/joint_states. Any number of inertias and couplings, by name, so a
# model with more masses than the paper's three fits the same message.
# SI units: rad, rad/s, N*m, m/s, s.

std_msgs/Header header                  # stamp: the cycle's simulation time; frame_id empty

# The inertias (the paper's J1, J2, Jn: engine, vehicle, absorber), one entry each.
string[] inertia_names
float64[] inertia_angles                # rad
float64[] inertia_speeds                # rad/s

# The couplings (a spring and a damper between two inertias: the shaft C, the absorber Cn).
# Twist: the near inertia's angle (on the engine's side, through a gear's ratio) less the
# far one's, so that torque = stiffness * twist + damping * twist rate. The absorber's
# entry is its state: twist and twist rate against the inertia it sits on.
string[] coupling_names
float64[] coupling_twists               # rad
float64[] coupling_twist_rates          # rad/s
float64[] coupling_torques              # N*m: the torque it transmits (spring and damper)

float64 engine_torque                   # N*m: the engine's torque on J1, mean and excitation
float64 load_torque                     # N*m: the road load on the vehicle inertia
float64 vehicle_speed                   # m/s

# The input in effect: which one sets the mean engine torque, its value and its age.
uint8 SOURCE_PARAMETER = 0              # no input arrived yet: engine.mean_torque applies
uint8 SOURCE_TORQUE = 1                 # engine/torque, N*m
uint8 SOURCE_THROTTLE = 2               # engine/throttle, pedal 0..1
uint8 SOURCE_STALE = 3                  # inputs stopped: zero torque, zero throttle
uint8 input_source
float64 mean_torque                     # N*m: the mean engine torque in effect
float64 throttle                        # 0..1: the pedal in effect (NaN when none applies)
float64 input_age                       # s since the input in effect arrived (NaN when none)
