"""The closed-form checks, as the test suite states them: every test of the kernel and physics
modules listed below is run by pytest and reported as one row (its docstring's first line says
what it compares with, and where that reference comes from).
"""
from __future__ import annotations

import ast
import subprocess
import sys
import tempfile
import xml.etree.ElementTree as ET
from pathlib import Path

from orchestrator.validation import Check, Section

REPO = Path(__file__).resolve().parents[2]
MODULES = ("tests/test_zhai.py", "tests/test_vehicle.py", "tests/test_contact_normal.py",
           "tests/test_contact_creep.py", "tests/test_contact_geometry.py", "tests/test_track_bridge_physics.py")


def _docstrings(path: Path) -> dict[str, str]:
    """First docstring line of each test function (and the module's, under '')."""
    tree = ast.parse(path.read_text())
    out = {"": (ast.get_docstring(tree) or "").strip().splitlines()[0:1]}
    out[""] = out[""][0] if out[""] else ""
    for node in ast.walk(tree):
        if isinstance(node, ast.FunctionDef) and node.name.startswith("test"):
            doc = (ast.get_docstring(node) or "").strip()
            out[node.name] = doc.splitlines()[0] if doc else ""
    return out


def run(out: Path, quick: bool = False) -> Section:
    out.mkdir(parents=True, exist_ok=True)
    tests = [REPO / m for m in MODULES if (REPO / m).is_file()]
    with tempfile.TemporaryDirectory() as tmp:
        junit = Path(tmp) / "junit.xml"
        proc = subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", f"--junitxml={junit}",
                               *map(str, tests)], cwd=REPO, capture_output=True, text=True)
        if not junit.is_file():
            raise RuntimeError(f"pytest did not run the closed-form checks (exit {proc.returncode}):\n{proc.stdout[-2000:]}"
                               f"\n{proc.stderr[-2000:]}")
        root = ET.parse(junit).getroot()
    docs = {t.stem: _docstrings(t) for t in tests}
    checks = []
    for case in root.iter("testcase"):
        module = case.get("classname", "").split(".")[-1]
        name = case.get("name", "")
        func = name.split("[")[0]
        failed = case.find("failure") is not None or case.find("error") is not None
        skipped = case.find("skipped") is not None
        doc = docs.get(module, {}).get(func) or docs.get(module, {}).get("", "")
        checks.append(Check(f"`{module}::{name}`", float("nan"), None, "", "as asserted in the test",
                            None if skipped else not failed, doc or "see the test"))
    text = (f"The kernels' and models' checks against closed forms and independent computations, run by pytest "
            f"from {', '.join(f'`{m}`' for m in MODULES)} ({len(checks)} checks). Each row's source is the test's "
            "own statement of its reference.")
    return Section("Closed-form checks", tuple(checks), text)
