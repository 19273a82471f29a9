"""Worker processes of extract-features die with their parent (a SIGKILLed run leaves none)."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().split(")")[-1].split()[0]
    except FileNotFoundError:
        return False
    return state != "Z"


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="prctl(PR_SET_PDEATHSIG) is Linux's")
def test_pool_workers_die_when_the_parent_is_killed(tmp_path: Path) -> None:
    marks = tmp_path / "marks"
    marks.mkdir()
    (tmp_path / "slow_loader.py").write_text(
        textwrap.dedent(f"""
        import os, time
        from pathlib import Path
        def load(path, recover=False):
            (Path({str(marks)!r}) / str(os.getpid())).touch()  # this worker is busy now
            time.sleep(120)
    """)
    )
    script = tmp_path / "parent.py"
    script.write_text(
        textwrap.dedent("""
        from interseg_cli.features.config import FeatureConfig
        from interseg_cli.features.job import JobSettings, run_pool
        from interseg_cli.features.textons import TextonCodebook
        import slow_loader

        if __name__ == "__main__":
            s = JobSettings(features=FeatureConfig(), codebook=TextonCodebook.default(),
                            loader=slow_loader.load)
            run_pool(["a", "b"], s, jobs=2)
    """)
    )
    env = dict(os.environ, PYTHONPATH=f"{REPO}{os.pathsep}{tmp_path}")
    parent = subprocess.Popen([sys.executable, str(script)], env=env)
    try:
        for _ in range(1200):
            if len(list(marks.iterdir())) >= 2 or parent.poll() is not None:
                break
            time.sleep(0.1)
        kids = [int(p.name) for p in marks.iterdir()]
        assert len(kids) == 2 and all(_alive(k) for k in kids), "the workers did not start"
    finally:
        parent.send_signal(signal.SIGKILL)
        parent.wait()
    deadline = time.time() + 20
    while time.time() < deadline and any(_alive(k) for k in kids):
        time.sleep(0.1)
    assert not any(_alive(k) for k in kids), "workers outlived their killed parent"
