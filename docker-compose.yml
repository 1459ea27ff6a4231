# Redis (append-only persistence), the API and N workers, sharing the blob volume:
#   docker compose up --build --scale worker=4
# Swagger UI at http://localhost:8000/docs.
name: raildyn

x-service: &service
  build: .
  image: raildyn:latest
  restart: unless-stopped
  environment:
    RAILDYN_REDIS_URL: redis://redis:6379/0
    # comma-separated API keys, from the shell or an .env file next to this one; empty: no authentication
    RAILDYN_API_KEYS: ${RAILDYN_API_KEYS:-}
    # time series, PSDs, figures and reports: one volume that the API and every worker mount
    RAILDYN_BLOB_URL: /var/lib/raildyn/blobs
  volumes:
    - blobs:/var/lib/raildyn/blobs
  depends_on:
    redis:
      condition: service_healthy

services:
  redis:
    image: redis:7-alpine
    command: ["redis-server", "--appendonly", "yes", "--appendfsync", "everysec", "--save", ""]
    restart: unless-stopped
    volumes:
      - redis-data:/data
    healthcheck:
      test: ["CMD", "redis-cli", "ping"]
      interval: 5s
      timeout: 3s
      retries: 10

  api:
    <<: *service
    # two processes: what bench/bench_service.py measured (status polls over 1500 req/s on 2 CPUs)
    command: ["uvicorn", "app.main:app", "--host", "0.0.0.0", "--port", "8000", "--workers", "2"]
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
  blobs:
