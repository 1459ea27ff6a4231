"""An S3-compatible server owned by the tests: moto's standalone server (``moto[server]``, in-memory, the
S3 protocol over HTTP) on a free loopback port, with one bucket; pausable with SIGSTOP as a store that
stops answering (a restarted in-memory server would have lost its bucket)."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time

import httpx

from tests.redis_server import free_port

#: Credentials moto accepts (any); the service reads them as any S3 client does, from the environment.
CREDENTIALS = {"AWS_ACCESS_KEY_ID": "raildyn-test", "AWS_SECRET_ACCESS_KEY": "raildyn-test-secret",
               "AWS_DEFAULT_REGION": "us-east-1"}


class S3Server:
    def __init__(self, bucket: str = "raildyn-test") -> None:
        self.port, self.bucket = free_port(), bucket
        self.endpoint = f"http://127.0.0.1:{self.port}"
        self.proc: subprocess.Popen | None = None

    @property
    def env(self) -> dict[str, str]:
        """What the API and the workers need to reach it: the standard variables of every S3 client."""
        return {"AWS_ENDPOINT_URL": self.endpoint, **CREDENTIALS}

    def start(self, timeout_s: float = 30.0) -> None:
        self.proc = subprocess.Popen([sys.executable, "-m", "moto.server", "-H", "127.0.0.1", "-p", str(self.port)],
                                     stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
        deadline = time.monotonic() + timeout_s
        while True:
            if self.proc.poll() is not None:
                raise RuntimeError(f"moto server on port {self.port} exited with {self.proc.returncode}")
            try:
                httpx.get(self.endpoint + "/moto-api/", timeout=1)
                break
            except httpx.HTTPError:
                if time.monotonic() > deadline:
                    raise RuntimeError(f"moto server on port {self.port} did not answer in {timeout_s} s") from None
                time.sleep(0.1)
        self.client().create_bucket(Bucket=self.bucket)

    def client(self):
        import boto3

        return boto3.client("s3", endpoint_url=self.endpoint, region_name=CREDENTIALS["AWS_DEFAULT_REGION"],
                            aws_access_key_id=CREDENTIALS["AWS_ACCESS_KEY_ID"],
                            aws_secret_access_key=CREDENTIALS["AWS_SECRET_ACCESS_KEY"])

    def objects(self, prefix: str = "") -> dict[str, int]:
        """{key: size} of every object under ``prefix``."""
        out: dict[str, int] = {}
        for page in self.client().get_paginator("list_objects_v2").paginate(Bucket=self.bucket, Prefix=prefix):
            out.update((o["Key"], o["Size"]) for o in page.get("Contents", []))
        return out

    def pause(self) -> None:
        assert self.proc is not None
        os.kill(self.proc.pid, signal.SIGSTOP)

    def resume(self) -> None:
        assert self.proc is not None
        os.kill(self.proc.pid, signal.SIGCONT)

    def stop(self) -> None:
        if self.proc is not None and self.proc.poll() is None:
            self.resume()
            self.proc.kill()
            self.proc.wait(10)
