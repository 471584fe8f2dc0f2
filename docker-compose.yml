# The planning service as two containers from one image, sharing the SQLite database on a volume:
#   docker compose up --build -d
#   curl -s http://127.0.0.1:8000/healthz
# Settings are environment variables (see docs/service.md); put them in a .env file next to this one,
# e.g. PDE_API_TOKEN=..., PDE_VEHICLES=solo=udpout:192.168.1.10:14550.
# For PostgreSQL set DATABASE_URL=postgresql+psycopg://user:password@host:5432/db in both services
# (the volume is then only needed by nobody, and more worker containers may run on other machines).

x-service: &service
  build: .
  image: pde-search:latest
  restart: unless-stopped
  volumes:
    - pde-data:/data
  environment: &environment
    DATABASE_URL: ${DATABASE_URL:-sqlite:////data/pde_search.db}
    PDE_LOG_LEVEL: ${PDE_LOG_LEVEL:-info}
    PDE_LEASE_S: ${PDE_LEASE_S:-60}
    PDE_COMPUTE_BUDGET: ${PDE_COMPUTE_BUDGET:-2e10}

services:
  api:
    <<: *service
    environment:
      <<: *environment
      PDE_HOST: 0.0.0.0
      PDE_PORT: "8000"
      # the container binds 0.0.0.0, so reads are protected (PDE_PROTECT_READS=auto) and the API refuses
      # to start without a token: put PDE_API_TOKEN=<secret> in .env (or PDE_PROTECT_READS=off, knowingly)
      PDE_API_TOKEN: ${PDE_API_TOKEN:-}
      PDE_PROTECT_READS: ${PDE_PROTECT_READS:-auto}
      PDE_VEHICLES: ${PDE_VEHICLES:-}
      PDE_MAX_BODY_BYTES: ${PDE_MAX_BODY_BYTES:-65536}
    ports:
      # the host side binds 127.0.0.1 only; publish on another address deliberately (and set PDE_API_TOKEN)
      - "127.0.0.1:${PDE_PORT:-8000}:8000"
    healthcheck:
      # 200 only when the database answers and a worker heartbeat is recent
      test: ["CMD", "python", "-c", "import urllib.request; urllib.request.urlopen('http://127.0.0.1:8000/healthz', timeout=5)"]
      interval: 30s
      timeout: 10s
      start_period: 30s
      retries: 3

  worker:
    <<: *service
    command: ["python", "-m", "worker"]
    environment:
      <<: *environment
      # processes x threads: the default uses every core of the container once (1 process x all cores)
      PDE_WORKER_PROCESSES: ${PDE_WORKER_PROCESSES:-1}
    # SIGTERM: stop claiming, hand the running plan back at the end of its iteration
    stop_signal: SIGTERM
    stop_grace_period: 60s

volumes:
  pde-data:
