"""Ctrl-C during a run (issue 10): no traceback, what was recorded is written with status
"interrupted", exit code 130, and no extracted FMU copy is left in the temp folder."""
from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import threading
import time

from tests.scenarios import plain_track



def test_ctrl_c_writes_what_was_recorded_and_exits_130(tmp_path, built_fmus):
    scenario = tmp_path / "long.toml"
    scenario.write_text(plain_track(120.0, out=None))
    temp = tmp_path / "tmp"
    temp.mkdir()
    out = tmp_path / "run"
    proc = subprocess.Popen([sys.executable, "-m", "orchestrator.cli", "run", str(scenario), "--out", str(out)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, env=dict(os.environ, TMPDIR=str(temp)))
    seen = bytearray()
    started = threading.Event()

    def read_progress():  # tqdm's bar on stderr shows that the stepping loop runs
        while chunk := proc.stderr.read1(256):
            seen.extend(chunk)
            if b"co-simulation:" in seen and b"step" in seen:
                started.set()
    reader = threading.Thread(target=read_progress, daemon=True)
    reader.start()
    assert started.wait(120), f"the run never started stepping: {seen.decode(errors='replace')[-2000:]}"
    time.sleep(1.0)
    proc.send_signal(signal.SIGINT)
    stdout = proc.communicate(timeout=120)[0].decode()
    reader.join(10)
    errors = seen.decode(errors="replace")
    assert proc.returncode == 130, f"exit {proc.returncode}\n{stdout}\n{errors[-3000:]}"
    assert "Traceback" not in errors and "interrupted by the user" in errors
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "interrupted"
    assert 0.0 < summary["run"]["end_time_s"] < 120.0
    assert (out / "timeseries.csv").stat().st_size > 0
    assert list(temp.iterdir()) == [], f"left in the temp folder: {list(temp.iterdir())}"
