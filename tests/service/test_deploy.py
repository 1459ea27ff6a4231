"""docker-compose.yml and the Dockerfile start what they name.

Where Docker Compose is installed, ``docker compose config`` validates the file. Without it (as on the
test machines), each promise is checked against what it points at: a command resolves to a module or
app that imports, its options parse, every variable passed is a field of the Settings, every volume
exists and the blob volume is where the image's settings look, the health checks compile and hit a
real route, and the Redis command line is accepted by a real redis-server.
"""

from __future__ import annotations

import importlib
import importlib.util
import os
import re
import shutil
import subprocess
import time
import tomllib
from pathlib import Path

import pytest
import yaml
from redis import Redis
from redis.exceptions import AuthenticationError

from service.config import Settings
from tests.redis_server import free_port

from .utils import ROOT

COMPOSE_FILE = ROOT / "docker-compose.yml"
#: Variables the built services may pass besides settings: read by the S3 client (botocore) and by
#: prometheus_client's multiprocess mode.
LIBRARY_VARIABLES = {"AWS_ENDPOINT_URL", "AWS_ACCESS_KEY_ID", "AWS_SECRET_ACCESS_KEY", "AWS_DEFAULT_REGION",
                     "PROMETHEUS_MULTIPROC_DIR"}
TEST_PASSWORD = "composeTest0password"


def interpolate(text: str, env: dict[str, str]) -> str:
    """Compose's ``${VAR}``, ``${VAR:-default}`` and ``${VAR:?error}`` with ``env`` (a missing required
    variable fails, as compose does)."""
    def one(m: re.Match) -> str:
        var, op, arg = m.group(1), m.group(2) or "", m.group(3) or ""
        if env.get(var):
            return env[var]
        if op == ":?":
            raise AssertionError(f"{var} is required: {arg}")
        return arg if op == ":-" else ""

    return re.sub(r"\$\{(\w+)(?:(:[-?])([^}]*))?\}", one, text)


@pytest.fixture(scope="module")
def compose() -> dict:
    return yaml.safe_load(COMPOSE_FILE.read_text())


def _compose_cli() -> list[str] | None:
    for cmd in (["docker", "compose"], ["docker-compose"]):
        if shutil.which(cmd[0]) is None:
            continue
        if subprocess.run([*cmd, "version"], capture_output=True, timeout=30).returncode == 0:
            return cmd
    return None


def _dockerfile() -> list[str]:
    """The Dockerfile's instructions, one string each (continuation lines joined, comments dropped)."""
    text = (ROOT / "Dockerfile").read_text()
    lines = [ln for ln in text.splitlines() if not ln.lstrip().startswith("#")]
    return [re.sub(r"\s+", " ", s).strip() for s in "\n".join(lines).replace("\\\n", " ").split("\n") if s.strip()]


def _image_env() -> dict[str, str]:
    env: dict[str, str] = {}
    for ins in _dockerfile():
        if ins.startswith("ENV "):
            env.update(dict(re.findall(r"(\w+)=(\S+)", ins[4:])))
    return env


def _built(services: dict) -> dict:
    return {name: s for name, s in services.items() if s.get("build")}


def test_docker_compose_config_accepts_the_file():
    cli = _compose_cli()
    if cli is None:
        pytest.skip("Docker Compose is not installed: the structural tests below stand in for it")
    p = subprocess.run([*cli, "-f", str(COMPOSE_FILE), "config", "--quiet"], capture_output=True, text=True,
                       timeout=60)
    assert p.returncode == 0, p.stderr


def test_every_built_service_runs_a_command_that_exists(compose):
    built = _built(compose["services"])
    assert set(built) == {"api", "worker"}
    for name, service in built.items():
        assert service["build"] == "." and (ROOT / "Dockerfile").is_file(), name
        cmd = service["command"]
        if cmd[0] == "uvicorn":
            module, _, attr = cmd[1].partition(":")
            app = getattr(importlib.import_module(module), attr)
            assert callable(app), f"{name}: {cmd[1]} is not an ASGI app"
            # uvicorn's own parser: an option it does not know fails here as it would in the container
            importlib.import_module("uvicorn.main").main.make_context("uvicorn", list(cmd[1:]))
        elif cmd[:2] == ["python", "-m"]:
            spec = importlib.util.find_spec(cmd[2])
            assert spec is not None, f"{name}: python -m {cmd[2]}: no such module"
            if spec.submodule_search_locations:  # a package runs its __main__
                assert importlib.util.find_spec(f"{cmd[2]}.__main__") is not None, f"{name}: {cmd[2]}.__main__"
        else:
            pytest.fail(f"{name}: a command the test does not know how to resolve: {cmd}")


def test_the_image_installs_and_copies_what_the_commands_need():
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())
    deps = {re.split(r"[<>=!;\[ ]", d, maxsplit=1)[0].lower() for d in project["project"]["dependencies"]}
    assert "uvicorn" in deps  # the api's command
    ins = _dockerfile()
    copies = [i.split()[1] for i in ins if i.startswith("COPY ")]
    for package in project["tool"]["setuptools"]["packages"]["find"]["include"]:
        assert package.rstrip("*") in copies, f"the Dockerfile does not copy {package.rstrip('*')}"


def test_dependencies_are_installed_in_a_layer_before_the_source():
    ins = _dockerfile()
    copy_project = ins.index("COPY pyproject.toml ./")
    first_source = min(i for i, s in enumerate(ins) if s.startswith("COPY ") and "pyproject.toml" not in s)
    installs = [i for i, s in enumerate(ins) if s.startswith("RUN ") and "pip install" in s]
    assert any(copy_project < i < first_source for i in installs), "no dependency install before the source"
    after = [ins[i] for i in installs if i > first_source]
    assert after and all("--no-deps" in s for s in after), "the package install after the source pulls deps"


def test_every_variable_passed_is_a_setting(compose):
    fields = set(Settings.model_fields)
    for name, service in _built(compose["services"]).items():
        for var, value in service["environment"].items():
            if var in LIBRARY_VARIABLES:
                continue
            assert var.startswith("RAILDYN_") and var.removeprefix("RAILDYN_").lower() in fields, (name, var)
            # the value must validate as that setting
            if "${" not in str(value):
                Settings(**{var.removeprefix("RAILDYN_").lower(): value})
    for var in _image_env():
        if var.startswith("RAILDYN_"):
            assert var.removeprefix("RAILDYN_").lower() in fields, f"Dockerfile ENV {var}"


def test_volumes_exist_and_the_blob_volume_is_where_the_settings_look(compose):
    declared = set(compose.get("volumes") or {})
    for name, service in compose["services"].items():
        for v in service.get("volumes", []):
            source, target = v.split(":")[:2]
            if not source.startswith((".", "/")):
                assert source in declared, f"{name}: volume {source} is not declared"
            if source.startswith("."):
                assert (ROOT / source).exists(), f"{name}: {source} does not exist"
    image_blob = _image_env()["RAILDYN_BLOB_URL"]
    for name, service in _built(compose["services"]).items():
        blob = service["environment"]["RAILDYN_BLOB_URL"]
        if "://" in blob:  # an object store: test_the_s3_service_is_the_one_the_blob_settings_name
            continue
        assert blob == image_blob, f"{name}: blob store {blob}, the image prepares {image_blob}"
        assert any(v.split(":")[1] == blob for v in service["volumes"]), f"{name}: {blob} is not a volume"


def test_the_s3_service_is_the_one_the_blob_settings_name(compose):
    from urllib.parse import urlsplit

    services = compose["services"]
    env = {"S3_SECRET_ACCESS_KEY": "s3-secret", "REDIS_PASSWORD": TEST_PASSWORD}
    for name, service in _built(services).items():
        e = service["environment"]
        blob = urlsplit(e["RAILDYN_BLOB_URL"])
        if blob.scheme != "s3":
            continue
        endpoint = urlsplit(e["AWS_ENDPOINT_URL"])
        store = services[endpoint.hostname]  # a service of this file
        assert f":{endpoint.port}" in store["command"], f"{name}: {endpoint.netloc} is not where it listens"
        creds = {k: interpolate(v, env) for k, v in store["environment"].items()}
        assert interpolate(e["AWS_ACCESS_KEY_ID"], env) == creds["MINIO_ROOT_USER"], name
        assert interpolate(e["AWS_SECRET_ACCESS_KEY"], env) == creds["MINIO_ROOT_PASSWORD"], name
        # the bucket exists before the service starts: made by a one-shot service it waits for
        waits = {d for d, c in service["depends_on"].items() if c["condition"] == "service_completed_successfully"}
        made = [d for d in waits if f"s3/{blob.hostname}" in services[d]["entrypoint"]]
        assert made, f"{name}: nothing it waits for makes the bucket {blob.hostname}"
        init = services[made[0]]
        host = urlsplit(interpolate(init["environment"]["MC_HOST_s3"], env))
        assert (host.hostname, host.port) == (endpoint.hostname, endpoint.port), made[0]
        assert (host.username, host.password) == (creds["MINIO_ROOT_USER"], creds["MINIO_ROOT_PASSWORD"])
    # the image installs the s3 extra (s3fs), which an s3:// store needs
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    assert any("s3fs" in d for d in project["optional-dependencies"]["s3"])
    assert any("['optional-dependencies']['s3']" in i for i in _dockerfile() if i.startswith("RUN "))


def test_dependencies_wait_for_a_health_check_that_exists(compose):
    services = compose["services"]
    for name, service in services.items():
        for dep, cond in service.get("depends_on", {}).items():
            assert dep in services, f"{name} depends on an unknown service {dep}"
            if cond.get("condition") == "service_healthy":
                assert services[dep].get("healthcheck", {}).get("test"), f"{dep} has no health check"
        redis_url = service.get("environment", {}).get("RAILDYN_REDIS_URL")
        if redis_url:
            from urllib.parse import urlsplit

            url = urlsplit(interpolate(redis_url, {"REDIS_PASSWORD": TEST_PASSWORD}))
            assert url.hostname in services, f"{name}: {redis_url}"
            # the password the URL carries is the one that Redis requires
            redis_cmd = [interpolate(a, {"REDIS_PASSWORD": TEST_PASSWORD}) for a in services[url.hostname]["command"]]
            assert redis_cmd[redis_cmd.index("--requirepass") + 1] == url.password == TEST_PASSWORD, name


def test_health_checks_compile_and_hit_a_route(compose):
    from app.main import create_app

    paths = set(create_app().openapi()["paths"])
    services = compose["services"]
    for name, service in _built(services).items():
        test = service["healthcheck"]["test"]
        assert test[:3] == ["CMD", "python", "-c"], name
        compile(test[3], f"{name} healthcheck", "exec")
        for port, path in re.findall(r"http://localhost:(\d+)(/[\w/]*)", test[3]):
            assert path in paths, f"{name}: health check path {path} is not a route"
            assert port in service["command"], f"{name}: health check on {port}, the server on another port"
        for var in re.findall(r"os\.environ\['(\w+)'\]", test[3]):
            assert var in service["environment"], f"{name}: health check reads {var}, which is not set"
    api = services["api"]
    assert f"{api['command'][api['command'].index('--port') + 1]}:" in api["ports"][0].split(":", 1)[1] + ":"


def test_workers_scale(compose):
    worker = compose["services"]["worker"]
    assert "container_name" not in worker and "ports" not in worker  # so --scale worker=N works


def test_redis_accepts_the_compose_command_line(compose, tmp_path: Path):
    if shutil.which("redis-server") is None:
        pytest.skip("redis-server is not installed")
    redis = compose["services"]["redis"]
    env = {"REDIS_PASSWORD": TEST_PASSWORD}
    cmd = [interpolate(a, env) for a in redis["command"]]
    assert cmd[0] == "redis-server"
    port = free_port()
    proc = subprocess.Popen([*cmd, "--port", str(port), "--bind", "127.0.0.1", "--dir", str(tmp_path)],
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
    try:
        conn = Redis(port=port, password=TEST_PASSWORD, socket_connect_timeout=1, socket_timeout=2)
        for _ in range(100):
            if proc.poll() is not None:
                pytest.fail(f"redis-server refused the compose options: {proc.stdout.read().decode()[-500:]}")
            try:
                conn.ping()
                break
            except Exception:
                time.sleep(0.1)
        assert conn.config_get("appendonly")["appendonly"] == "yes"  # what docs/service.md promises
        assert conn.config_get("save")["save"] == ""
        with pytest.raises(AuthenticationError):  # without the password: refused
            Redis(port=port, socket_connect_timeout=1).ping()
        # the health check, pointed at this port: healthy with the service's password, not with another
        test = redis["healthcheck"]["test"]
        assert test[0] == "CMD-SHELL"
        line = test[1].replace("redis-cli", f"redis-cli -p {port}")
        auth = {k: interpolate(v, env) for k, v in redis["environment"].items()}
        assert subprocess.run(["sh", "-c", line], env={**os.environ, **auth}).returncode == 0
        wrong = {**auth, "REDISCLI_AUTH": "not-the-password"}
        assert subprocess.run(["sh", "-c", line], env={**os.environ, **wrong}, capture_output=True).returncode != 0
    finally:
        proc.terminate()
        proc.wait(timeout=10)
