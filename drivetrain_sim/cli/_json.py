"""Strict JSON for the tools' --json output: a non-finite number becomes null."""

import json
import math

import numpy as np


def finite_json(value):
    """Return value with every infinite or undefined float replaced by None (strict JSON)."""
    if isinstance(value, dict):
        return {k: finite_json(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [finite_json(v) for v in value]
    if isinstance(value, (float, np.floating)):
        return float(value) if math.isfinite(value) else None
    if isinstance(value, np.integer):
        return int(value)
    if isinstance(value, np.bool_):
        return bool(value)
    return value


def dumps(value):
    """Return value as indented strict JSON (no NaN or Infinity tokens)."""
    return json.dumps(finite_json(value), indent=2, allow_nan=False)
