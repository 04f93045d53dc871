"""The pieces the analysis and the recommendation share: parameters and speeds as dicts."""

import numpy as np


def parameters_dict(p):
    """Return a Drivetrain's parameters under the names of the results."""
    return {'engine_inertia': p.engine_inertia, 'vehicle_inertia': p.vehicle_inertia,
            'shaft_stiffness': p.shaft_stiffness, 'shaft_damping': p.shaft_damping,
            'absorber_enabled': bool(p.absorber_enabled),
            'absorber_stiffness': p.absorber_stiffness, 'absorber_inertia': p.absorber_inertia,
            'absorber_damping': p.absorber_damping,
            'absorber_frequency_rad_s': p.absorber_frequency,
            'excitation_amplitude': p.excitation_amplitude}


def float_list(values):
    """Return floats: an infinite or undefined value becomes None (as JSON has no inf)."""
    return [float(v) if np.isfinite(v) else None for v in np.asarray(values, dtype=float)]


def speeds(scale, w):
    """Return an excitation frequency w, rad/s, with its engine rpm and vehicle km/h."""
    return {'frequency_rad_s': float(w), 'engine_rpm': float(scale.engine_rpm(w)),
            'vehicle_speed_km_h': float(scale.vehicle_speed_km_h(w))}
