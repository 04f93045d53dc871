"""drivetrain_sim: torsional vibrations of a car drivetrain with a tuned absorber."""
