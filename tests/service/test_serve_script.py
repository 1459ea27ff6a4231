"""``bash scripts/serve`` with a local RAILDYN_REDIS_URL on a free port where nothing answers: it starts
a redis-server there, the API and a worker; a POSTed example finishes; Ctrl-C stops the API and worker."""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import httpx
import pytest

from app.examples import SCENARIOS

from .utils import ROOT, free_port, wait_until


def _alive(pid: int) -> bool:
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0] != "Z"
    except (OSError, IndexError):  # gone meanwhile
        return False


@pytest.mark.slow
def test_serve_starts_redis_at_the_urls_port_and_runs_an_example(tmp_path):
    redis_port, api_port = free_port(), free_port()
    env = {**os.environ, "PY": sys.executable, "RAILDYN_REDIS_URL": f"redis://127.0.0.1:{redis_port}/0",
           "RAILDYN_PORT": str(api_port), "RAILDYN_API_WORKERS": "1",
           "NUMBA_CACHE_DIR": os.environ.get("NUMBA_CACHE_DIR", str(ROOT / ".numba_cache"))}
    log = tmp_path / "serve.log"
    with log.open("w") as out:
        proc = subprocess.Popen(["bash", "scripts/serve"], cwd=ROOT, env=env, stdout=out, stderr=subprocess.STDOUT,
                                start_new_session=True)
    redis_pid = None
    try:
        wait_until(lambda: "raildyn API on" in log.read_text() or proc.poll() is not None, 180,
                   what="scripts/serve to bring the API up")
        text = log.read_text()
        assert proc.poll() is None, text
        assert f"starting redis-server on port {redis_port}" in text
        redis_pid = int(Path(re.search(r"kill \$\(cat (\S+redis\.pid)\)", text).group(1)).read_text())
        url = f"http://127.0.0.1:{api_port}"
        example = SCENARIOS["quick"]["value"]
        r = httpx.post(url + "/scenarios", json=example, timeout=30)
        assert r.status_code == 202, r.text

        def finished():
            state = httpx.get(f"{url}/scenarios/{r.json()['id']}", timeout=10).json()
            return state if state["status"] in ("finished", "failed") else None

        state = wait_until(finished, 120, 0.2, what="the example to finish")
        assert state["status"] == "finished", state["error"]
        assert state["result"]["models"]["linear"]["acceleration"]["front"]["max"] > 0
    finally:
        os.killpg(proc.pid, signal.SIGINT)  # Ctrl-C
        try:
            proc.wait(30)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
        if redis_pid is not None:  # the script leaves its Redis running on purpose; this test stops it
            os.kill(redis_pid, signal.SIGTERM)
    # nothing of the script's own is left (the Redis it started is daemonized in a session of its own)
    time.sleep(0.5)
    left = subprocess.run(["pgrep", "-g", str(proc.pid)], capture_output=True, text=True).stdout.split()
    # a killed worker handed to init may wait there as a zombie for a moment: dead, holding nothing
    left = [p for p in left if _alive(int(p))]
    what = subprocess.run(["ps", "-o", "pid,ppid,stat,cmd", "-p", ",".join(left)], capture_output=True,
                          text=True).stdout if left else ""
    assert not left, what + log.read_text()[-2000:]
