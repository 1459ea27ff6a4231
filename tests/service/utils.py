"""Helpers of the service tests: request factories, polling, worker and server processes."""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path

import httpx
from redis import Redis
from rq import Worker

from service.config import Settings

ROOT = Path(__file__).resolve().parents[2]

#: Timings shortened so that lost jobs are noticed within seconds.
FAST = {"lost_after_s": 4.0, "heartbeat_interval_s": 0.3, "enqueue_grace_s": 1.0, "sweep_interval_s": 0.5,
        "progress_interval_s": 0.1}


def short_scenario(speed_kmh: float = 200.0, amplitude_mm: float = 0.5, **extra) -> dict:
    """A Table 4-like harmonic scenario cut to 2 s so a run takes milliseconds."""
    return {"speed_kmh": speed_kmh,
            "track": {"type": "harmonic", "amplitude_mm": amplitude_mm, "wavelength_m": 71.22},
            "duration_s": 2, "sample_rate_hz": 100, **extra}


def long_scenario() -> dict:
    """A scenario running several seconds (non-linear model, long run): time to kill its worker (900 s of
    track, 1.5 s on an idle core, once ended before a loaded machine's polls saw it under way)."""
    return {"speed_kmh": 100, "track": {"type": "harmonic", "amplitude_mm": 0.5, "wavelength_m": 71.22},
            "models": ["nonlinear"], "duration_s": 1800, "sample_rate_hz": 20}


def wait_until(predicate: Callable[[], object], timeout_s: float = 30.0, interval_s: float = 0.1,
               what: str = "condition") -> object:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        value = predicate()
        if value:
            return value
        time.sleep(interval_s)
    raise AssertionError(f"timed out after {timeout_s} s waiting for {what}")


def poll_status(client, path: str, timeout_s: float = 60.0,
                until: tuple[str, ...] = ("finished", "failed")) -> dict:
    """GET ``path`` until its status is one of ``until``; returns the body."""
    def done() -> dict | None:
        body = client.get(path).json()
        return body if body.get("status") in until else None

    return wait_until(done, timeout_s, 0.1, what=f"{path} to reach {until}")  # type: ignore[return-value]


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def service_env(settings: Settings) -> dict[str, str]:
    """Environment of a worker or uvicorn process configured like ``settings``."""
    env = dict(os.environ)
    env.update({f"RAILDYN_{k.upper()}": str(v) for k, v in settings.model_dump().items()})
    env.setdefault("NUMBA_CACHE_DIR", str(ROOT / ".numba_cache"))
    env["PYTHONPATH"] = str(ROOT) + os.pathsep + env.get("PYTHONPATH", "")
    return env


def horses(worker_pid: int) -> list[int]:
    """Pids of a worker's work horses (its children; each lives in a process group of its own)."""
    out = []
    for d in Path("/proc").iterdir():
        if d.name.isdigit():
            try:
                stat = (d / "stat").read_text()
            except OSError:
                continue
            if int(stat.rsplit(")", 1)[1].split()[1]) == worker_pid:
                out.append(int(d.name))
    return out


class Workers:
    """Starts ``python -m worker`` processes and kills them (with their work horses) at teardown."""

    def __init__(self, settings: Settings) -> None:
        self.settings = settings
        self.procs: list[subprocess.Popen] = []
        self.conn = Redis.from_url(settings.redis_url)

    def start(self, n: int = 1, *extra: str, wait: bool = True) -> list[subprocess.Popen]:
        before = len(Worker.all_keys(connection=self.conn))
        new = [subprocess.Popen([sys.executable, "-m", "worker", "--log-level", "WARNING", *extra],
                                cwd=ROOT, env=service_env(self.settings), start_new_session=True)
               for _ in range(n)]
        self.procs += new
        if wait:
            wait_until(lambda: len(Worker.all_keys(connection=self.conn)) >= before + n, 60,
                       what=f"{n} worker(s) to register")
        return new

    @staticmethod
    def kill(proc: subprocess.Popen, sig: int = signal.SIGKILL) -> None:
        """Signal a worker and its work horses at once, as when its machine or container dies."""
        for pid in [proc.pid, *horses(proc.pid)]:
            try:
                os.kill(pid, sig)
            except ProcessLookupError:
                pass
        proc.wait(10)

    def stop_all(self) -> None:
        for p in self.procs:
            if p.poll() is None:
                self.kill(p)
        self.conn.close()


class LiveServer:
    """``uvicorn {app} [uvicorn_args]`` on a free loopback port (``app.main:app`` by default)."""

    def __init__(self, settings: Settings, *uvicorn_args: str, app: str = "app.main:app") -> None:
        self.port = free_port()
        self.url = f"http://127.0.0.1:{self.port}"
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "uvicorn", app, "--host", "127.0.0.1", "--port", str(self.port),
             "--log-level", "warning", *uvicorn_args], cwd=ROOT, env=service_env(settings), start_new_session=True)
        wait_until(self._up, 30, what="uvicorn to answer")

    def _up(self) -> bool:
        try:
            return httpx.get(self.url + "/health", timeout=1).status_code in (200, 503)
        except httpx.HTTPError:
            return False

    def stop(self) -> None:
        self.proc.send_signal(signal.SIGTERM)
        try:
            self.proc.wait(10)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait()
