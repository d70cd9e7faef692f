"""The static start: the state at t = 0 from which the first step starts at rest (INTERFACE.md).

Called with every unit in its initialisation mode (parameters set), it leaves them there with
consistent inputs and outputs in the system's value vector; the master then ends their
initialisation. What it does today: the vehicle publishes its static wheel loads; the
track_bridge unit is initialised under those loads (rails and deck at their static deflection);
then each wheelset is lowered onto its rails until the contact unit returns its static load
(secant iteration on the contact's direct feedthrough, on the summed load per wheelset).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from orchestrator.config import ConfigError
from subsystems.interface import WHEELS, WHEELSETS

STATIC_LOAD_NAMES = tuple(f"ws{j}.{s}.Fz_static" for j, s in WHEELS)


class StaticStartError(RuntimeError):
    """The static start did not converge: names the unit and the residual."""


@dataclass
class StaticStart:
    """What the static start found: the wheel loads the car carries at rest (N, per wheel in
    WHEELS order) and the wheelset heights it was seated at (m)."""

    static_loads: np.ndarray
    wheelset_z: np.ndarray


def static_loads(system) -> np.ndarray:
    veh = system.units["vehicle"]
    if not all(n in veh.variables for n in STATIC_LOAD_NAMES):
        raise ConfigError(f"{veh.path}: the vehicle must publish its static wheel loads ws{{j}}.{{s}}.Fz_static")
    return np.array(list(veh.get_dict(STATIC_LOAD_NAMES).values()))


def static_start(system) -> StaticStart:
    """Seat the car on the track at rest; every unit is in initialisation mode on entry and exit,
    except track_bridge and vehicle, whose initialisation this ends (their static state is fixed
    at exitInitializationMode)."""
    veh, tb, con = (system.units[r] for r in ("vehicle", "track_bridge", "contact"))
    system.pull("vehicle")
    p0 = static_loads(system)
    v = system.values
    fz_idx = system.idx([f"ws{j}.{s}.Fz" for j, s in WHEELS])
    v[fz_idx] = p0
    system.push("track_bridge")
    tb.exit_initialization()
    system.pull("track_bridge")
    z = seat_wheelsets(system, p0, fz_idx)
    veh.set_values({f"ws{j}.z0": z[j - 1] for j in WHEELSETS})
    veh.exit_initialization()
    system.pull("vehicle")
    return StaticStart(static_loads(system), z)


def seat_wheelsets(system, p0: np.ndarray, fz_idx: np.ndarray) -> np.ndarray:
    """Heights at which each wheelset's two wheels carry their static loads on the rails as
    they stand (secant iteration on the contact unit's direct feedthrough)."""
    v = system.values
    z_idx = system.idx([f"ws{j}.z" for j in WHEELSETS])
    rail = v[system.idx([f"ws{j}.{s}.rail_z" for j, s in WHEELS])].reshape(4, 2).mean(axis=1)
    target = p0.reshape(4, 2).sum(axis=1)

    def load(z: np.ndarray) -> np.ndarray:
        v[z_idx] = z
        system.push("contact")
        system.pull("contact")
        return v[fz_idx].reshape(4, 2).sum(axis=1)

    za, zb = rail - 2e-5, rail - 1e-4
    fa, fb = load(za), load(zb)
    for _ in range(60):
        denom = np.where(np.abs(fb - fa) > 0, fb - fa, 1.0)
        zc = zb - (fb - target) * (zb - za) / denom
        zc = np.minimum(zc, rail)  # never above the rail: no contact there
        za, fa = zb, fb
        zb, fb = zc, load(zc)
        if np.all(np.abs(fb - target) < 1e-9 * target):
            break
    else:
        raise StaticStartError(f"static initialisation: wheel loads {fb} did not reach the static loads {target} "
                               f"({system.units['contact'].path})")
    return zb
