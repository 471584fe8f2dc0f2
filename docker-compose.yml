# The planning service as two containers from one image, sharing the SQLite database on a volume:
#   cp .env.example .env         # then edit: every PDE_* setting (docs/service.md) goes in there
#   docker compose up --build -d
#   curl -s http://127.0.0.1:8000/healthz        # the map page: http://127.0.0.1:8000/
# Every variable in .env reaches both containers (env_file), so no setting is hand-picked here.
# PostgreSQL: DATABASE_URL=postgresql+psycopg://user:password@host:5432/db in .env (the volume is then
# needed by nobody, and more worker containers may run on other machines).
#
# Vehicles (PDE_VEHICLES): the API container does the MAVLink uploads.
#  - udpout:<vehicle ip>:<port>   the container sends to the vehicle; replies come back through Docker's NAT
#  - udpin:0.0.0.0:14550          the vehicle (or a telemetry-radio bridge) sends to this machine's UDP 14550,
#                                 published below (PDE_MAVLINK_UDP_PORT to change the host side)
#  - anything else (broadcast, several ports, a serial radio): run the API on the host's network,
#    docker compose -f docker-compose.yml -f docker-compose.host-network.yml up -d

x-service: &service
  build: .
  image: pde-search:latest
  restart: unless-stopped
  env_file:
    - path: .env
      required: false
  volumes:
    - pde-data:/data

services:
  api:
    <<: *service
    environment:
      # inside the container; the host side of the port is PDE_PORT (default 8000), on 127.0.0.1 only
      PDE_HOST: 0.0.0.0
      PDE_PORT: "8000"
      # the container binds 0.0.0.0, so reads are protected (PDE_PROTECT_READS=auto) and the API refuses
      # to start without a token: put PDE_API_TOKEN=<secret> in .env (or PDE_PROTECT_READS=off, knowingly)
    ports:
      # publish on another address deliberately (and set PDE_API_TOKEN)
      - "127.0.0.1:${PDE_PORT:-8000}:8000"
      # MAVLink from a vehicle to a udpin: connection of PDE_VEHICLES
      - "${PDE_MAVLINK_UDP_PORT:-14550}:14550/udp"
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
    healthcheck:
      # its own: a worker process in this container has a heartbeat younger than PDE_WORKER_TIMEOUT_S
      test: ["CMD", "python", "-m", "worker", "--check"]
      interval: 30s
      timeout: 10s
      start_period: 60s
      retries: 3
    # SIGTERM: stop claiming, hand the running plan back at the end of its iteration
    stop_signal: SIGTERM
    stop_grace_period: 60s

volumes:
  pde-data:
