"""SI unit strings used in the FMUs' modelDescription, and their FMI 2.0 BaseUnit exponents.

Unit names are products of factors joined by '.', with at most one '/', and an optional integer
exponent after a factor ("m/s2", "N.s/m", "kg.m2", "N.m/rad"). "1" is dimensionless, "1/s" a rate.
"""
from __future__ import annotations

import re

# Exponents of (kg, m, s, rad) for each factor.
_FACTORS: dict[str, dict[str, int]] = {
    "kg": {"kg": 1},
    "m": {"m": 1},
    "s": {"s": 1},
    "rad": {"rad": 1},
    "N": {"kg": 1, "m": 1, "s": -2},
    "Pa": {"kg": 1, "m": -1, "s": -2},
    "Hz": {"s": -1},
}
_TOKEN = re.compile(r"^([A-Za-z]+)(-?\d+)?$")


def base_exponents(unit: str) -> dict[str, int]:
    """FMI BaseUnit exponents of a unit string, e.g. 'N.s/m' -> {'kg': 1, 's': -1}."""
    if unit == "1":
        return {}
    parts = unit.split("/")
    if len(parts) > 2:
        raise ValueError(f"unit {unit!r}: at most one '/'")
    total: dict[str, int] = {}
    for sign, part in zip((1, -1), parts):
        if part == "1" and sign == 1 and len(parts) == 2:  # "1/s": a rate
            continue
        for token in part.split("."):
            match = _TOKEN.match(token)
            if not match or match.group(1) not in _FACTORS:
                raise ValueError(f"unit {unit!r}: unknown factor {token!r}; known: {', '.join(_FACTORS)}")
            power = int(match.group(2) or 1) * sign
            for base, exp in _FACTORS[match.group(1)].items():
                total[base] = total.get(base, 0) + exp * power
    return {k: v for k, v in total.items() if v != 0}
