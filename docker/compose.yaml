# `docker compose -f docker/compose.yaml up --build`: the service on localhost:8080 with its
# SQLite database in the `hp-data` volume. `GIT_COMMIT=$(git rev-parse HEAD) docker compose …`
# puts the commit into /metrics' build info.
services:
  human-perspective:
    build:
      context: ..
      dockerfile: docker/Dockerfile
      args:
        GIT_COMMIT: ${GIT_COMMIT:-}
    ports:
      - "127.0.0.1:8080:8080"
    environment:
      HP_WORKERS: "1"
      HP_TORCH_THREADS: "1"
      # HP_API_TOKEN: "change-me"   # every /v1 route then requires it
      # HP_CORS_ORIGINS: "https://app.example"
    volumes:
      - hp-data:/data
    stop_signal: SIGTERM
    stop_grace_period: 60s
volumes:
  hp-data:
