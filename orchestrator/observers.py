"""Observers of a run, updated at every step: derailment criteria and the decimated time history.

The criteria recorder follows the paper (Jin et al. 2016, section 2.4) and GB/T 5599-2019:
wheel uplift (vertical derailment, 28 mm) and lateral wheel-rail displacement (lateral
derailment, 94 mm) decide the verdict by default; the derailment coefficient Q/P, the unloading
rate dP/P and the wheelset (axle) lateral force are recorded beside them. Q/P is evaluated only
while the wheel carries at least ``QP_MIN_LOAD_FRACTION`` of its static load (a lifted wheel has
no meaningful Q/P; its danger shows in the uplift).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numba
import numpy as np

from orchestrator.config import CRITERIA_NAMES, CriteriaConfig
from subsystems.interface import WHEELS, WHEELSETS

QP_MIN_LOAD_FRACTION = 0.05
N_WHEELS = len(WHEELS)
N_WHEELSETS = len(WHEELSETS)
UPLIFT, LATERAL, QP, UNLOADING, AXLE = range(5)


@numba.njit(cache=True)
def update_criteria(values, fx_i, fy_i, fz_i, uplift_i, dy_i, deck_ay_i, deck_az_i, ground_i, p0, limits,
                    peak, peak_time, first_time, first_where, pda, pga, verdict_mask, pda_before, fz_max, t):
    """Update the per-wheel peaks (peak[criterion, wheel]) and first exceedance times.

    Wheel criteria use wheel index 0..7; the axle force uses wheelset index 0..3. ``pda_before``
    follows ``pda`` until a verdict criterion (``verdict_mask``) is first exceeded: the deck
    shaking that led to the derailment, without the impacts of a car already off its rails.
    ``fz_max[w]`` is the largest wheel load of each wheel at any step (impacts included).
    Returns the index of the first non-finite input value found, or -1."""
    for w in range(fz_i.shape[0]):
        fz = values[fz_i[w]]
        fy = values[fy_i[w]]
        if not (math.isfinite(fz) and math.isfinite(fy) and math.isfinite(values[uplift_i[w]])
                and math.isfinite(values[dy_i[w]]) and math.isfinite(values[fx_i[w]])):
            return w
        if fz > fz_max[w]:
            fz_max[w] = fz
        measures = (values[uplift_i[w]], abs(values[dy_i[w]]),
                    abs(fy) / fz if fz >= 0.05 * p0[w] else 0.0,
                    (p0[w] - fz) / p0[w])
        for c in range(4):
            m = measures[c]
            if m > peak[c, w]:
                peak[c, w] = m
                peak_time[c, w] = t
            if m >= limits[c] and first_time[c] < 0.0:
                first_time[c] = t
                first_where[c] = w
    for j in range(deck_ay_i.shape[0]):
        h = abs(values[fy_i[2 * j]] + values[fy_i[2 * j + 1]])
        if h > peak[AXLE, j]:
            peak[AXLE, j] = h
            peak_time[AXLE, j] = t
        if h >= limits[AXLE] and first_time[AXLE] < 0.0:
            first_time[AXLE] = t
            first_where[AXLE] = j
        ay = abs(values[deck_ay_i[j]])
        az = abs(values[deck_az_i[j]])
        if ay > pda[0]:
            pda[0] = ay
        if az > pda[1]:
            pda[1] = az
    ay = abs(values[ground_i[0]])
    az = abs(values[ground_i[1]])
    if ay > pga[0]:
        pga[0] = ay
    if az > pga[1]:
        pga[1] = az
    derailed = False
    for c in range(verdict_mask.shape[0]):
        if verdict_mask[c] and first_time[c] >= 0.0:
            derailed = True
    if not derailed:
        pda_before[0] = pda[0]
        pda_before[1] = pda[1]
    return -1


@numba.njit(cache=True)
def update_deck_peaks(values, deck_ay_i, deck_az_i, ground_i, monitor_i, first_time, verdict_mask, peaks):
    """Alternative deck-acceleration peaks beside ``pda`` (readings of DID), updated only until a
    verdict criterion is first exceeded (as ``pda_before``): peaks[0, :] lateral, peaks[1, :]
    vertical; column 0 the deck beneath the car relative to the ground (deck_a*_abs - ground.a*,
    the bridge's own response as the paper's eq 15 writes it), column 1 the absolute acceleration
    at the monitor point (a fixed midspan), column 2 that point relative to the ground
    (monitor_i[0] < 0: no monitor point, columns 1 and 2 stay zero)."""
    for c in range(verdict_mask.shape[0]):
        if verdict_mask[c] and first_time[c] >= 0.0:
            return
    gy = values[ground_i[0]]
    gz = values[ground_i[1]]
    for j in range(deck_ay_i.shape[0]):
        ry = abs(values[deck_ay_i[j]] - gy)
        rz = abs(values[deck_az_i[j]] - gz)
        if ry > peaks[0, 0]:
            peaks[0, 0] = ry
        if rz > peaks[1, 0]:
            peaks[1, 0] = rz
    if monitor_i[0] >= 0:
        my = values[monitor_i[0]]
        mz = values[monitor_i[1]]
        if abs(my) > peaks[0, 1]:
            peaks[0, 1] = abs(my)
        if abs(mz) > peaks[1, 1]:
            peaks[1, 1] = abs(mz)
        if abs(my - gy) > peaks[0, 2]:
            peaks[0, 2] = abs(my - gy)
        if abs(mz - gz) > peaks[1, 2]:
            peaks[1, 2] = abs(mz - gz)


@dataclass
class Verdict:
    derailed: bool
    criterion: str | None
    wheel: str | None
    time: float | None


def wheel_label(w: int) -> str:
    j, s = WHEELS[w]
    return f"ws{j}.{s}"


class CriteriaRecorder:
    """Per-step criteria over the value vector of a :class:`~orchestrator.system.System`."""

    def __init__(self, system, static_loads: np.ndarray, criteria: CriteriaConfig):
        def idx(fmt):
            return system.idx([fmt.format(j=j, s=s) for j, s in WHEELS])

        self.fx_i, self.fy_i, self.fz_i = idx("ws{j}.{s}.Fx"), idx("ws{j}.{s}.Fy"), idx("ws{j}.{s}.Fz")
        self.uplift_i, self.dy_i = idx("ws{j}.{s}.uplift"), idx("ws{j}.{s}.dy")
        self.deck_ay_i = system.idx([f"ws{j}.deck_ay_abs" for j in WHEELSETS])
        self.deck_az_i = system.idx([f"ws{j}.deck_az_abs" for j in WHEELSETS])
        self.ground_i = system.idx(["ground.ay", "ground.az"])
        self.p0 = np.asarray(static_loads, dtype=float)
        axle_load_kn = 2.0 * float(np.mean(self.p0)) / 1e3
        self.axle_limit = criteria.axle_lateral_force_limit or (15.0 + axle_load_kn / 3.0) * 1e3
        self.limits = np.array([criteria.uplift_limit, criteria.lateral_limit, criteria.derailment_coefficient_limit,
                                criteria.unloading_rate_limit, self.axle_limit])
        self.verdict_criteria = criteria.verdict
        self.peak = np.zeros((5, N_WHEELS))
        self.peak[UNLOADING] = -np.inf
        self.peak_time = np.zeros((5, N_WHEELS))
        self.first_time = -np.ones(5)
        self.first_where = -np.ones(5, dtype=np.int64)
        self.pda = np.zeros(2)
        self.pda_before = np.zeros(2)
        self.verdict_mask = np.array([name in criteria.verdict for name in CRITERIA_NAMES])
        self.pga = np.zeros(2)
        self.fz_max = np.zeros(N_WHEELS)
        # readings of DID beside pda_before, up to the derailment (m/s2): [lateral, vertical] x
        # [beneath the car relative to the ground, monitor midspan absolute, monitor midspan relative]
        monitor = ("monitor.ay_abs", "monitor.az_abs")
        self.monitor_i = (system.idx(monitor) if all(n in system.index for n in monitor)
                          else -np.ones(2, dtype=np.int64))
        self.deck_peaks_before = np.zeros((2, 3))

    def update(self, values: np.ndarray, t: float) -> int:
        bad = update_criteria(values, self.fx_i, self.fy_i, self.fz_i, self.uplift_i, self.dy_i, self.deck_ay_i,
                              self.deck_az_i, self.ground_i, self.p0, self.limits, self.peak, self.peak_time,
                              self.first_time, self.first_where, self.pda, self.pga, self.verdict_mask,
                              self.pda_before, self.fz_max, t)
        update_deck_peaks(values, self.deck_ay_i, self.deck_az_i, self.ground_i, self.monitor_i, self.first_time,
                          self.verdict_mask, self.deck_peaks_before)
        return bad

    def verdict(self) -> Verdict:
        hits = [(self.first_time[c], name) for c, name in enumerate(CRITERIA_NAMES)
                if name in self.verdict_criteria and self.first_time[c] >= 0.0]
        if not hits:
            return Verdict(False, None, None, None)
        t, name = min(hits)
        c = CRITERIA_NAMES.index(name)
        where = int(self.first_where[c])
        label = f"ws{WHEELSETS[where]}" if c == AXLE else wheel_label(where)
        return Verdict(True, name, label, float(t))

    def exceedances(self) -> dict[str, dict | None]:
        out = {}
        for c, name in enumerate(CRITERIA_NAMES):
            if self.first_time[c] < 0:
                out[name] = None
            else:
                where = int(self.first_where[c])
                out[name] = {"time_s": float(self.first_time[c]),
                             "where": f"ws{WHEELSETS[where]}" if c == AXLE else wheel_label(where)}
        return out


class HistoryRecorder:
    """The value vector sampled every ``every`` steps into a preallocated array."""

    def __init__(self, names: list[str], n_steps: int, every: int):
        self.names = ["time"] + list(names)
        self.every = every
        self.rows = np.full((n_steps // every + 2, len(self.names)), np.nan)
        self.count = 0

    def record(self, step: int, t: float, values: np.ndarray) -> None:
        if step % self.every == 0 and self.count < self.rows.shape[0]:
            row = self.rows[self.count]
            row[0] = t
            row[1:] = values
            self.count += 1

    def data(self) -> np.ndarray:
        return self.rows[:self.count]

    def column(self, name: str) -> np.ndarray:
        return self.rows[:self.count, self.names.index(name)]
