# One image for the API and the workers of the raildyn service.
#   docker build -t raildyn .
#   docker run -p 8000:8000 -e RAILDYN_REDIS_URL=redis://host:6379/0 raildyn                 # API
#   docker run -e RAILDYN_REDIS_URL=redis://host:6379/0 raildyn python -m worker             # a worker
FROM python:3.11-slim

ENV PYTHONDONTWRITEBYTECODE=1 \
    PYTHONUNBUFFERED=1 \
    NUMBA_CACHE_DIR=/var/cache/raildyn/numba \
    RAILDYN_BLOB_URL=/var/lib/raildyn/blobs \
    MPLCONFIGDIR=/tmp/matplotlib

WORKDIR /srv/raildyn
# Dependencies first, in a layer of their own: it depends on pyproject.toml only, so a source change
# reuses it from the build cache instead of reinstalling numba, scipy and matplotlib.
COPY pyproject.toml ./
# with the s3 extra: the blob store on S3-compatible object storage (docker-compose.yml uses it)
RUN python -c "import tomllib; p = tomllib.load(open('pyproject.toml', 'rb'))['project']; print('\\n'.join(p['dependencies'] + p['optional-dependencies']['s3']))" \
        > /tmp/requirements.txt \
    && pip install --no-cache-dir -r /tmp/requirements.txt \
    && rm /tmp/requirements.txt
COPY raildyn_core ./raildyn_core
COPY service ./service
COPY app ./app
COPY worker ./worker
# the package itself, without touching the dependencies installed above
RUN pip install --no-cache-dir --no-deps . \
    && useradd --system --uid 10001 raildyn \
    && mkdir -p "$NUMBA_CACHE_DIR" "$RAILDYN_BLOB_URL" \
    && chown raildyn "$NUMBA_CACHE_DIR" "$RAILDYN_BLOB_URL"
USER raildyn
# compile the numba kernels into the image, so no container (and no job) pays compilation
RUN python -c "import raildyn_core; raildyn_core.warmup()"

EXPOSE 8000
CMD ["uvicorn", "app.main:app", "--host", "0.0.0.0", "--port", "8000"]
