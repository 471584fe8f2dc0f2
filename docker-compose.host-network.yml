# The API on the host's network, for vehicle links that Docker's port publishing cannot carry
# (UDP broadcast, several ports) and for a serial telemetry radio:
#   docker compose -f docker-compose.yml -f docker-compose.host-network.yml up -d
# The API then listens on the host's PDE_PORT (default 8000) on 127.0.0.1 (set PDE_HOST in .env to
# publish it elsewhere, with PDE_API_TOKEN), and PDE_VEHICLES connections are the host's own.
services:
  api:
    network_mode: host
    ports: !reset []
    environment:
      PDE_HOST: ${PDE_HOST:-127.0.0.1}
      PDE_PORT: ${PDE_PORT:-8000}
    healthcheck:
      test: ["CMD", "sh", "-c", "python -c \"import urllib.request; urllib.request.urlopen('http://127.0.0.1:$${PDE_PORT}/healthz', timeout=5)\""]
    # a serial radio: uncomment, and use PDE_VEHICLES=name=/dev/ttyUSB0,57600
    # devices:
    #   - /dev/ttyUSB0:/dev/ttyUSB0
