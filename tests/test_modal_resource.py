"""The bridge FMU ships its design's modal analysis (resources/modal_basis.npz, written at build):
an instance reads it instead of solving the eigenproblem. It must equal a fresh analysis, and a
file made from other parameters or other code must be ignored, not used."""
from __future__ import annotations

import dataclasses
import zipfile
from pathlib import Path

import numpy as np
import pytest

from subsystems.track_bridge import model as M
from subsystems.track_bridge.parameters import load_design

ROOT = Path(__file__).resolve().parents[1]
PAPER = load_design(ROOT / "subsystems" / "track_bridge" / "designs" / "jin2016.toml")


def stored(tmp_path, built_fmus) -> Path:
    with zipfile.ZipFile(built_fmus["track_bridge"]) as zf:
        target = tmp_path / "modal_basis.npz"
        target.write_bytes(zf.read("resources/modal_basis.npz"))
    return target


@pytest.mark.slow
def test_shipped_modal_analysis_equals_a_fresh_one(tmp_path, built_fmus):
    shipped = M.load_modal(stored(tmp_path, built_fmus), M.modal_fingerprint(PAPER.bridge, None))
    assert shipped is not None, "the FMU's modal file does not match the current parameters and code"
    fresh = M.compute_modal(PAPER.bridge, None)  # independent solve in this process
    np.testing.assert_allclose(shipped.frequencies, fresh.frequencies, rtol=1e-9)
    # mode shapes are defined up to sign (and within near-degenerate clusters up to rotation):
    # compare what the kernel uses, the lateral and vertical participation summed over each cluster
    for a, b in ((shipped.gamma_lateral, fresh.gamma_lateral), (shipped.gamma_vertical, fresh.gamma_vertical)):
        np.testing.assert_allclose(np.sum(a ** 2), np.sum(b ** 2), rtol=1e-8)  # effective modal mass
    assert [k.kind.split(" (")[0] for k in shipped.kinds] == [k.kind.split(" (")[0] for k in fresh.kinds]
    assert shipped.n_free == fresh.n_free


def test_a_modal_file_of_other_parameters_is_ignored(tmp_path, built_fmus):
    path = stored(tmp_path, built_fmus)
    heavier = dataclasses.replace(PAPER.bridge, girder_mass_per_length=PAPER.bridge.girder_mass_per_length * 1.01)
    assert M.load_modal(path, M.modal_fingerprint(heavier, None)) is None
    assert M.load_modal(path, M.modal_fingerprint(PAPER.bridge, 80.0)) is None  # another cut-off
    assert M.load_modal(tmp_path / "missing.npz", M.modal_fingerprint(PAPER.bridge, None)) is None


def test_a_corrupt_modal_file_is_ignored_not_fatal(tmp_path, built_fmus):
    path = stored(tmp_path, built_fmus)
    data = path.read_bytes()
    for cut in (100, len(data) // 2, len(data) - 10):
        path.write_bytes(data[:cut])
        assert M.load_modal(path, M.modal_fingerprint(PAPER.bridge, None)) is None
