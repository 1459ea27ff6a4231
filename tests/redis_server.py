"""A redis-server owned by the tests: a free loopback port, a temporary directory, and a check that the
server answering on that port is the process we started (so no test ever flushes someone else's Redis).
"""

from __future__ import annotations

import shutil
import socket
import subprocess
import tempfile
import time

from redis import Redis


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class RedisServer:
    """``redis-server`` on a free port in a directory of its own; restartable on the same port and data.

    ``persistent=True`` turns on append-only persistence with fsync always (restart tests); otherwise
    nothing is written to disk. ``password`` is the default user's ``requirepass``; ``extra`` more
    command-line options (ACL users, a TLS port).
    """

    def __init__(self, persistent: bool = False, port: int | None = None, password: str | None = None,
                 extra: tuple[str, ...] = ()) -> None:
        if shutil.which("redis-server") is None:
            raise RuntimeError("redis-server is not installed (Debian: apt-get install redis-server)")
        self.port = port or free_port()
        self.dir = tempfile.mkdtemp(prefix="raildyn-test-redis-")
        self.persistent = persistent
        self.password, self.extra = password, extra
        self.proc: subprocess.Popen | None = None

    @property
    def url(self) -> str:
        return f"redis://127.0.0.1:{self.port}/0"

    def start(self, timeout_s: float = 20.0) -> None:
        persistence = (["--appendonly", "yes", "--appendfsync", "always"] if self.persistent
                       else ["--appendonly", "no"])
        self.proc = subprocess.Popen(
            ["redis-server", "--port", str(self.port), "--bind", "127.0.0.1", "--dir", self.dir, "--save", "",
             *persistence, "--logfile", "redis.log",
             *(["--requirepass", self.password] if self.password else []), *self.extra],
            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        conn = Redis(port=self.port, password=self.password, socket_connect_timeout=1, socket_timeout=2)
        deadline = time.monotonic() + timeout_s
        try:
            while True:
                if self.proc.poll() is not None:
                    raise RuntimeError(f"redis-server on port {self.port} exited with {self.proc.returncode} "
                                       f"(see {self.dir}/redis.log)")
                try:
                    pid = int(conn.info("server")["process_id"])
                    if conn.ping() and not conn.info("persistence").get("loading", 0):
                        break
                except Exception:
                    pid = None
                if time.monotonic() > deadline:
                    raise RuntimeError(f"redis-server on port {self.port} did not answer in {timeout_s} s")
                time.sleep(0.02)
            if pid != self.proc.pid:  # another process owns the port: never touch it
                self.proc.kill()
                raise RuntimeError(f"port {self.port} is answered by process {pid}, not our redis-server")
        finally:
            conn.close()

    def crash(self) -> None:
        """SIGKILL, as when the Redis machine dies."""
        if self.proc is not None and self.proc.poll() is None:
            self.proc.kill()
            self.proc.wait(10)

    def stop(self) -> None:
        self.crash()
        shutil.rmtree(self.dir, ignore_errors=True)
