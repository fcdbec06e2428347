# The service in a container: `docker compose -f docker/compose.yaml up` (README).
# Build stage: Rust + PyPI's torch wheel (it carries libtorch), as scripts/bootstrap.sh does.
FROM rust:1.95-bookworm AS build
RUN apt-get update && apt-get install -y --no-install-recommends python3 python3-venv && rm -rf /var/lib/apt/lists/*
ENV HP_TORCH_VENV=/opt/torch
WORKDIR /src
COPY . .
RUN bash scripts/bootstrap.sh && . scripts/env.sh && cargo build --release --locked

# Runtime stage: the binary and libtorch's shared libraries (the binary's rpath points into
# the venv, so the venv keeps its path).
FROM debian:bookworm-slim
RUN apt-get update && apt-get install -y --no-install-recommends libgomp1 ca-certificates && rm -rf /var/lib/apt/lists/* \
    && useradd --system --home /data hp && mkdir -p /data && chown hp /data
COPY --from=build /opt/torch/lib/python3.11/site-packages/torch/lib /opt/torch/lib/python3.11/site-packages/torch/lib
COPY --from=build /src/target/release/human-perspective /usr/local/bin/human-perspective
USER hp
ENV HP_LISTEN=0.0.0.0:8080 HP_DATA_DIR=/data
EXPOSE 8080
VOLUME /data
ENTRYPOINT ["/usr/local/bin/human-perspective", "serve"]
