# Scale-out: `docker compose -f docker/compose.yaml up --build`: the service on localhost:8080
# behind nginx (`lb`, docker/nginx.conf: round-robin over the API replicas, the event streams
# unbuffered), HP_API_REPLICAS (2) API replicas that serve HTTP and train nothing,
# HP_WORKER_REPLICAS (2) workers that only train, and PostgreSQL (its data in the `pg-data`
# volume) holding the models and the job queue they share. A running job holds a lease that
# its worker's heartbeat renews; when a worker dies, another takes the job over once the lease
# (HP_JOB_LEASE_SECS, 30 s) has expired. `docker compose … up --scale worker=4` changes a
# count while it runs. POSTGRES_PASSWORD (default `hp`) sets the database's password: set it,
# URL-safe, before the first start anywhere but a laptop.
#
# Single machine, SQLite: `docker compose -f docker/compose.yaml --profile single up --build
# human-perspective`: the one service that serves and trains, on localhost:8081, with its
# SQLite database in the `hp-data` volume (naming the service starts it alone).
#
# `GIT_COMMIT=$(git rev-parse HEAD) docker compose …` puts the commit into /metrics' build info.

# The service's image (docker/Dockerfile; its ENTRYPOINT is `human-perspective serve`), one
# build shared by every service that runs it.
x-human-perspective: &human-perspective
  image: human-perspective:${HP_IMAGE_TAG:-local}
  build:
    context: ..
    dockerfile: docker/Dockerfile
    args:
      GIT_COMMIT: ${GIT_COMMIT:-}
  # SIGTERM: the server stops accepting, puts a job it is training back in the queue and
  # exits within a second or two (docs/service.md).
  stop_signal: SIGTERM
  stop_grace_period: 60s

# What the API replicas and the workers share.
x-scale-out-environment: &scale-out-environment
  HP_DATABASE: postgres://${POSTGRES_USER:-hp}:${POSTGRES_PASSWORD:-hp}@postgres:5432/${POSTGRES_DB:-hp}
  # Each replica's pool; PostgreSQL's max_connections (below) must cover all of them.
  HP_DATABASE_MAX_CONNECTIONS: "10"
  # HP_JOB_LEASE_SECS: "30"     # how long a dead worker's job waits before another takes it
  # HP_API_TOKEN: "change-me"   # every /v1 route then requires it (give all replicas the same)
  # HP_CORS_ORIGINS: "https://app.example"

services:
  postgres:
    image: postgres:16-bookworm
    restart: unless-stopped
    environment:
      POSTGRES_USER: ${POSTGRES_USER:-hp}
      POSTGRES_PASSWORD: ${POSTGRES_PASSWORD:-hp}
      POSTGRES_DB: ${POSTGRES_DB:-hp}
    # 10 connections per replica: room for about 20 replicas.
    command: ["postgres", "-c", "max_connections=200"]
    volumes:
      - pg-data:/var/lib/postgresql/data
    healthcheck:
      # $$: the container's variables, not compose's.
      test: ["CMD-SHELL", "pg_isready -q -U \"$${POSTGRES_USER}\" -d \"$${POSTGRES_DB}\""]
      interval: 5s
      timeout: 5s
      retries: 12
      start_period: 10s
    stop_grace_period: 60s

  # HTTP only: uploads, renders, models, the job queue's API and its event streams.
  api:
    <<: *human-perspective
    command: ["--role", "api"]
    restart: unless-stopped
    environment:
      <<: *scale-out-environment
      HP_TORCH_THREADS: "1"
    # No host port: reached through `lb`. Each replica's /data (the image's VOLUME, an
    # anonymous volume per container) holds only scratch files.
    deploy:
      replicas: ${HP_API_REPLICAS:-2}
    depends_on:
      postgres:
        condition: service_healthy

  # Training only; serves just /healthz and /metrics (on 8080 inside the network).
  worker:
    <<: *human-perspective
    command: ["--role", "worker"]
    restart: unless-stopped
    environment:
      <<: *scale-out-environment
      # One job at a time per replica, one libtorch thread: scale with replicas.
      HP_WORKERS: "1"
      HP_TORCH_THREADS: "1"
    # Each replica's /data (an anonymous volume per container) holds only its runs' scratch
    # files.
    deploy:
      replicas: ${HP_WORKER_REPLICAS:-2}
    depends_on:
      postgres:
        condition: service_healthy

  lb:
    image: nginx:stable
    restart: unless-stopped
    ports:
      - "127.0.0.1:8080:80"
    volumes:
      - ./nginx.conf:/etc/nginx/conf.d/default.conf:ro
    # nginx resolves `api` per request, so it may start first; this only orders the start.
    depends_on:
      - api

  # The single-machine variant (profile `single`): serves and trains, SQLite in `hp-data`.
  human-perspective:
    <<: *human-perspective
    profiles: ["single"]
    ports:
      - "127.0.0.1:8081:8080"
    environment:
      HP_WORKERS: "1"
      HP_TORCH_THREADS: "1"
      # HP_API_TOKEN: "change-me"   # every /v1 route then requires it
      # HP_CORS_ORIGINS: "https://app.example"
    volumes:
      - hp-data:/data

volumes:
  pg-data:
  hp-data:
