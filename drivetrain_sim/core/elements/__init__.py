"""
The element library: the parts a drivetrain is described with, one module per kind.

Each element has a name, its quantities (Quantity: key, unit, range), and
says what it adds to the assembled chain (assembly.py): inertias, rigid
constraints (an ideal gear), springs and dampers, as the components of
Modelica's Mechanics.Rotational and openTorsion's elements do. An element
that is linear in pieces (a clutch, backlash, a gearbox's gears) says so
through Element.piecewise(): hybrid.HybridSimulator steps its pieces as
modes, and its constraints() and springs() are its linearization. An
element with states of its own that no linear matrix holds (the pendulum
absorber's swing) adds its torque through Element.torque, which the steppers
take for the kinds of assembly.STEPPED_TORQUES.
numpy only; no ROS, no YAML.
"""

__all__ = [
    'absorber',
    'assembly',
    'base',
    'clutch',
    'elasto_backlash',
    'excitation',
    'gear',
    'gearbox',
    'inertia',
    'pendulum',
    'spring_damper',
]
