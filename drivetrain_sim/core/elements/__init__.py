"""
The element library: the parts a drivetrain is described with, one module per kind.

Each element has a name, its quantities (Quantity: key, unit, range), and
says what it adds to the assembled chain (assembly.py): inertias, rigid
constraints (an ideal gear), springs and dampers, as the components of
Modelica's Mechanics.Rotational and openTorsion's elements do. An element
whose torque depends on the state in a way the linear matrices cannot hold
(a pendulum absorber's own states; a clutch, backlash) adds it through
Element.torque, which the steppers take for the kinds of
assembly.STEPPED_TORQUES.
numpy only; no ROS, no YAML.
"""

__all__ = [
    'absorber',
    'assembly',
    'base',
    'excitation',
    'gear',
    'inertia',
    'pendulum',
    'spring_damper',
]
