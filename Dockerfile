# One image for the planning service: docker-compose.yml runs it as the API and as the worker.
#   docker build -t pde-search .
#   docker run -p 127.0.0.1:8000:8000 -v pde-data:/data --env-file .env pde-search   # API + map page
#   docker run -v pde-data:/data --env-file .env pde-search python -m worker     # worker (health: python -m worker --check)
FROM python:3.11-slim

ENV PYTHONDONTWRITEBYTECODE=1 \
    PYTHONUNBUFFERED=1 \
    PIP_NO_CACHE_DIR=1 \
    PIP_DISABLE_PIP_VERSION_CHECK=1 \
    # numba's on-disk cache: site-packages is read-only for the service user
    NUMBA_CACHE_DIR=/var/cache/numba

WORKDIR /srv/pde-search

# every dependency ships manylinux wheels (numba, llvmlite, pyproj, psycopg-binary, pymavlink): no compiler needed
COPY pyproject.toml README.md ./
COPY pde_search ./pde_search
COPY app ./app
COPY worker ./worker
RUN pip install ".[postgres]"

RUN useradd --system --uid 10001 --user-group --home-dir /srv/pde-search pde \
 && mkdir -p /data "$NUMBA_CACHE_DIR" \
 && chown pde:pde /data "$NUMBA_CACHE_DIR"
USER pde

# compile every kernel of the planners and flight models into the image's cache (pde-search warm-up), so a new
# worker is ready in seconds; a host with another CPU model would recompile them all at the worker's start
# (minutes, /healthz "starting"); see NUMBA_CPU_NAME above
RUN pde-search warm-up

# PDE_HOST=0.0.0.0 makes PDE_PROTECT_READS=auto protect reads: give PDE_API_TOKEN at run time
ENV DATABASE_URL=sqlite:////data/pde_search.db \
    PDE_HOST=0.0.0.0 \
    PDE_PORT=8000
VOLUME ["/data"]
EXPOSE 8000 14550/udp

# the API; the worker service runs `python -m worker` from the same image
CMD ["sh", "-c", "exec uvicorn app.main:app --host \"$PDE_HOST\" --port \"$PDE_PORT\" --proxy-headers"]
