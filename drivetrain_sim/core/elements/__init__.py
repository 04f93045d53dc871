"""
The element library: the parts a drivetrain is described with, one module per kind.

Each element has a name, its quantities (Quantity: key, unit, range), and
says what it adds to the assembled chain (assembly.py): inertias, rigid
constraints (an ideal gear), springs and dampers, as the components of
Modelica's Mechanics.Rotational and openTorsion's elements do. An element
whose torque depends on the state in a way the linear matrices cannot hold
(a clutch, backlash) will add it through Element.torque; none does yet.
numpy only; no ROS, no YAML.
"""

__all__ = [
    'absorber',
    'assembly',
    'base',
    'excitation',
    'gear',
    'inertia',
    'spring_damper',
]
