# Redis (append-only persistence, a password), an S3-compatible object store (MinIO) with the bucket,
# the API and N workers:
#   cp docs/compose.env.example .env   # then set the two secrets in it
#   docker compose up --build --scale worker=4
# Swagger UI at http://localhost:8000/docs, metrics at http://localhost:8000/metrics (docs/deploy.md).
name: raildyn

x-environment: &environment
  # the password is the one Redis requires below (letters and digits: it sits in a URL)
    RAILDYN_REDIS_URL: redis://:${REDIS_PASSWORD:?set REDIS_PASSWORD in .env}@redis:6379/0
    # comma-separated API keys, from the shell or an .env file next to this one; empty: no authentication
    RAILDYN_API_KEYS: ${RAILDYN_API_KEYS:-}
    # the key the scraper sends to /metrics (besides any API key); empty with no API keys: /metrics is open
    RAILDYN_METRICS_KEY: ${RAILDYN_METRICS_KEY:-}
    RAILDYN_LOG_FORMAT: ${RAILDYN_LOG_FORMAT:-json}
    # time series, PSDs, figures and reports: the bucket s3-init makes, through the S3 protocol
    RAILDYN_BLOB_URL: s3://raildyn/blobs
    AWS_ENDPOINT_URL: http://s3:9000
    AWS_ACCESS_KEY_ID: ${S3_ACCESS_KEY_ID:-raildyn}
    AWS_SECRET_ACCESS_KEY: ${S3_SECRET_ACCESS_KEY:?set S3_SECRET_ACCESS_KEY in .env}
    AWS_DEFAULT_REGION: us-east-1

x-service: &service
  build: .
  image: raildyn:latest
  restart: unless-stopped
  environment: *environment
  depends_on:
    redis:
      condition: service_healthy
    s3-init:
      condition: service_completed_successfully

services:
  redis:
    image: redis:7-alpine
    command: ["redis-server", "--appendonly", "yes", "--appendfsync", "everysec", "--save", "",
              "--requirepass", "${REDIS_PASSWORD:?set REDIS_PASSWORD in .env}"]
    restart: unless-stopped
    environment:
      REDISCLI_AUTH: ${REDIS_PASSWORD:?set REDIS_PASSWORD in .env}  # redis-cli's password, off its command line
    volumes:
      - redis-data:/data
    healthcheck:
      # redis-cli exits 0 on an error reply too: only PONG is healthy
      test: ["CMD-SHELL", "redis-cli ping | grep -q PONG"]
      interval: 5s
      timeout: 3s
      retries: 10

  s3:
    image: minio/minio:latest
    command: ["server", "/data", "--address", ":9000", "--console-address", ":9001"]
    restart: unless-stopped
    environment:
      MINIO_ROOT_USER: ${S3_ACCESS_KEY_ID:-raildyn}
      MINIO_ROOT_PASSWORD: ${S3_SECRET_ACCESS_KEY:?set S3_SECRET_ACCESS_KEY in .env}
    volumes:
      - s3-data:/data
    healthcheck:
      test: ["CMD", "mc", "ready", "local"]
      interval: 5s
      timeout: 3s
      retries: 10

  s3-init:
    # makes the bucket once (an existing one is kept), then exits
    image: minio/mc:latest
    environment:
      MC_HOST_s3: http://${S3_ACCESS_KEY_ID:-raildyn}:${S3_SECRET_ACCESS_KEY:?set S3_SECRET_ACCESS_KEY in .env}@s3:9000
    entrypoint: ["mc", "mb", "--ignore-existing", "s3/raildyn"]
    depends_on:
      s3:
        condition: service_healthy

  api:
    <<: *service
    # two processes: what bench/bench_service.py measured (status polls over 1500 req/s on 2 CPUs)
    command: ["uvicorn", "app.main:app", "--host", "0.0.0.0", "--port", "8000", "--workers", "2"]
    environment:
      <<: *environment
      # request latency summed over the two processes (prometheus_client's multiprocess mode)
      PROMETHEUS_MULTIPROC_DIR: /tmp/raildyn-prometheus
    ports:
      - "8000:8000"
    healthcheck:
      test: ["CMD", "python", "-c",
             "import sys, urllib.request; sys.exit(urllib.request.urlopen('http://localhost:8000/health').status != 200)"]
      interval: 10s
      timeout: 5s
      retries: 5
      start_period: 10s

  worker:
    <<: *service
    command: ["python", "-m", "worker"]
    # SIGTERM makes RQ finish the running job first; a job cut short later is re-enqueued
    stop_grace_period: 2m
    healthcheck:
      test: ["CMD", "python", "-c",
             "import os; from redis import Redis; Redis.from_url(os.environ['RAILDYN_REDIS_URL']).ping()"]
      interval: 15s
      timeout: 5s
      retries: 3
      start_period: 30s

volumes:
  redis-data:
  s3-data:
