"""Scenario texts the tests write: the [units.*] block and a short run of the car on plain track."""
from __future__ import annotations

from pathlib import Path

FMU_DIR = Path(__file__).resolve().parents[1] / "fmus"


def units_block(vehicle, track_bridge, contact) -> str:
    """The three [units.<role>] tables with their FMU paths."""
    return (f'[units.vehicle]\nfmu = "{vehicle}"\n[units.track_bridge]\nfmu = "{track_bridge}"\n'
            f'[units.contact]\nfmu = "{contact}"\n')


def plain_track(stop_time: float, out: str | None = "out", fmus: Path = FMU_DIR, ground: str = 'source = "none"') -> str:
    """The car on plain track (the ground design) for ``stop_time`` s, no plots."""
    text = f"[simulation]\nstop_time = {stop_time!r}\n"
    text += units_block(fmus / "vehicle.fmu", fmus / "track_bridge_ground.fmu", fmus / "contact.fmu")
    text += f"[ground_motion]\n{ground}\n[output]\n"
    if out is not None:
        text += f'directory = "{out}"\n'
    return text + "plots = false\n"
