"""Service settings, read from ``RAILDYN_*`` environment variables (pydantic-settings)."""

from __future__ import annotations

from functools import lru_cache
from typing import Literal

from pydantic import Field
from pydantic_settings import BaseSettings, SettingsConfigDict

from service.storage.blobs import default_blob_url


class Settings(BaseSettings):
    """Everything the API and the workers share; each field is ``RAILDYN_<NAME>`` in the environment."""

    model_config = SettingsConfigDict(env_prefix="RAILDYN_", extra="ignore")

    redis_url: str = Field(default="redis://localhost:6379/0", description="Redis holding jobs and results")
    key_prefix: str = Field(default="raildyn", description="prefix of the service's own Redis keys")
    queue: str = Field(default="raildyn", description="RQ queue of single scenarios and analyses")
    sync_queue: str = Field(default="raildyn-sync",
                            description="RQ queue of the synchronous analyses' cache misses (service.deferred), served "
                                        "before the first queue: a waiting request is never behind queued scenarios")
    batch_queue: str = Field(default="raildyn-batch",
                             description="RQ queue of batch scenarios, served after the first queue")
    max_batch_size: int = Field(default=5000, ge=1, description="most scenarios in one batch (413 beyond)")
    job_timeout_factor: float = Field(default=4.0, gt=0,
                                      description="job timeout = factor x estimated wall time + margin")
    job_timeout_margin_s: float = Field(default=60.0, ge=0, description="added to every job timeout, s")
    job_retries: int = Field(default=2, ge=0, description="RQ retries of a job whose work horse died")
    max_attempts: int = Field(default=3, ge=1,
                              description="jobs enqueued for one scenario before it is failed as lost")
    heartbeat_interval_s: float = Field(default=2.0, gt=0, description="a running job's heartbeat, s")
    lost_after_s: float = Field(default=60.0, gt=0,
                                description="a started job silent this long is taken as lost, s")
    enqueue_grace_s: float = Field(default=30.0, ge=0,
                                   description="a job younger than this is never taken as lost, s")
    sweep_interval_s: float = Field(default=30.0, gt=0,
                                    description="period of the API's sweep for lost jobs, s")
    progress_interval_s: float = Field(default=0.5, gt=0, description="least time between progress writes, s")
    blob_url: str = Field(default_factory=default_blob_url,
                          description="blob store of time series, PSDs, figures and reports: a directory or an "
                                      "fsspec URL (s3://bucket/prefix with the s3 extra)")
    blob_retry_s: float = Field(default=30.0, ge=0,
                                description="a worker retries a failing blob store write (permission, full disk, "
                                            "time-out) with back-off this long, s, then fails the run as storage "
                                            "(retryable); never past its job time-out")
    timeseries_retention_days: float = Field(
        default=0.0, ge=0, description="drop time series and figures this many days after a run finished, "
                                       "keeping results and PSDs; 0 keeps them")
    blob_sweep_interval_s: float = Field(default=3600.0, gt=0,
                                         description="period of the API's retention and orphan-blob sweep, s")
    orphan_grace_s: float = Field(default=3600.0, ge=0,
                                  description="a blob folder no record names is removed once this old, s")
    # hardening (issue 9)
    redis_timeout_s: float = Field(default=3.0, gt=0,
                                   description="socket timeout of the API's Redis calls, s (then 503)")
    health_timeout_s: float = Field(default=0.5, gt=0,
                                    description="connect and socket timeout of /health's own Redis client, s")
    worker_ttl_s: int = Field(default=30, ge=16,
                              description="RQ worker TTL, s: an idle worker beats every ttl - 15 s and /health "
                                          "stops counting one silent for that plus 5 s")
    worker_reconnect_max_s: float = Field(default=30.0, gt=0,
                                          description="longest back-off of a worker waiting for Redis, s")
    max_body_bytes: int = Field(default=16 * 1024 * 1024, ge=1024,
                                description="largest request body, bytes (413 before parsing)")
    max_work_steps: int = Field(default=50_000_000, ge=1,
                                description="most integration steps (all models) of one scenario (422 beyond)")
    # work bounded before it is built (issue 21): every request's planned work is estimated at admission
    max_stored_samples: int = Field(
        default=1_440_000, ge=1, description="most time-series samples one scenario stores, duration x sample rate "
        "x models (422 beyond): the default 1.44 M is the longest run, 3600 s, at the default 200 Hz with both "
        "models, about 0.46 GB of blobs at 320 bytes a sample")
    max_batch_stored_samples: int = Field(
        default=100_000_000, ge=1, description="most time-series samples the scenarios of one batch store together "
        "(422 beyond; about 32 GB of blobs)")
    max_planned_steps: int = Field(
        default=1_000_000_000, ge=1, description="most integration steps one request plans: a batch's scenarios "
        "together, a domain analysis's runs together (422 beyond)")
    max_job_timeout_s: int = Field(
        default=21_600, ge=60, description="longest job time-out, s (6 h): a request whose estimate asks for more "
        "is refused (422), so no job's time-out exceeds it")
    batch_status_max_age_s: float = Field(
        default=1.0, ge=0, description="GET /batches/{id} serves a status document built at most this long ago, "
        "s (built by one request, shared through Redis by every API process); 0 builds it on every request")
    base_url: str = Field(
        default="", description="public URL of the service (https://raildyn.example.org/api) that Location headers "
        "start with; empty: Location is a relative reference (/scenarios/{id}), never built from the Host header")
    api_keys: str = Field(default="", description="comma-separated API keys; empty: no authentication")
    max_queued_per_key: int = Field(default=10_000, ge=1,
                                    description="most unfinished tasks one API key may have (429 beyond)")
    max_queued_steps_per_key: int = Field(
        default=10_000_000_000, ge=1, description="most integration steps the unfinished tasks of one API key may "
        "plan together (429 beyond): ten requests at RAILDYN_MAX_PLANNED_STEPS")
    queue_full_retry_after_s: int = Field(default=30, ge=1, description="Retry-After of that 429, s")
    # operating on several machines (issue 27)
    metrics_key: str = Field(
        default="", description="bearer key that GET /metrics also accepts (for the scraper, which then needs no "
        "user's API key); with neither this nor RAILDYN_API_KEYS set, /metrics is open")
    log_format: Literal["text", "json"] = Field(
        default="text", description="log lines of the API and the workers: text, or json (one JSON object a line, "
        "with an event, ids and times for every job start, finish, failure and retry)")
    # chunked batches (issue 24): a batch's new scenarios run as RQ jobs of several scenarios each
    chunk_target_s: float = Field(
        # 30: each job costs its work horse about 85 ms of CPU (the fork, RQ, the first run's copy-on-write
        # faults), and the estimates are generous (a 20 s sweep scenario: 0.28 s estimated, 0.03 s run), so
        # 5 s chunks ran half a second each and spent 15 % of it on the job (docs/service.md)
        default=30.0, ge=0, description="a batch's scenarios are run in RQ jobs (chunks) of about this much estimated "
        "run time each, s (0: one job per scenario); a chunk's time-out is computed from the sum of its scenarios' "
        "estimates")
    chunk_max_scenarios: int = Field(default=200, ge=1, description="most scenarios in one chunk")
    # no request thread computes (issue 22, item 5): service.deferred
    sync_wait_s: float = Field(
        default=10.0, ge=0, le=300, description="a synchronous analysis missing from the cache is computed by a "
        "queued job; the request waits this long for it, s, then answers 503 with Retry-After (the same request "
        "answers 200 once the job is done)")

    @property
    def queues(self) -> list[str]:
        """Every queue the service fills, in the order a worker serves them."""
        return [self.sync_queue, self.queue, self.batch_queue]

    @property
    def api_key_list(self) -> list[str]:
        return [k.strip() for k in self.api_keys.split(",") if k.strip()]


@lru_cache
def get_settings() -> Settings:
    return Settings()
