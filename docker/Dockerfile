# syntax=docker/dockerfile:1
# The service in a container: `docker compose -f docker/compose.yaml --profile single up --build
# human-perspective` (one process, SQLite; docs/configuration.md), or the scale-out (docs/scaling.md).
# tests/container.rs rebuilds the runtime stage's file set from this file's
# `COPY --from=build` lines, its ENV, ENTRYPOINT and HEALTHCHECK, and runs the binary with it.

# Build stage: Rust + PyPI's torch wheel (it carries libtorch), as scripts/bootstrap.sh does.
FROM rust:1.95-bookworm AS build
# The project's scripts are bash (env.sh reads BASH_SOURCE); RUN's default is dash.
SHELL ["/bin/bash", "-euo", "pipefail", "-c"]
RUN apt-get update && apt-get install -y --no-install-recommends python3 python3-venv \
    && rm -rf /var/lib/apt/lists/*
ENV HP_TORCH_VENV=/opt/torch
WORKDIR /src
# Torch before the sources: this layer (5 GB) is rebuilt only when the bootstrap changes.
COPY scripts/bootstrap.sh scripts/cached-venv.sh scripts/
RUN bash scripts/bootstrap.sh
COPY . .
# The commit the build reports in /metrics' human_perspective_build_info (optional).
ARG GIT_COMMIT=""
# Cargo's registry and target dir persist across builds (BuildKit cache mounts), so a source
# edit recompiles only this crate; the binary is copied out of the cache.
RUN --mount=type=cache,target=/usr/local/cargo/registry \
    --mount=type=cache,target=/src/target \
    . scripts/env.sh \
    && HP_GIT_COMMIT="$GIT_COMMIT" cargo build --release --locked \
    && cp target/release/human-perspective /usr/local/bin/human-perspective

# Runtime stage: the binary and the shared libraries it loads, and nothing else: 0.46 GB of the
# venv's 2.6 GB (all of torch/lib and nvidia/cu13/lib, which the stage copied before issue 30).
# The binary's rpath points into the venv's torch/lib, so the libraries keep their paths;
# libtorch_cpu.so finds libgomp.so.1 beside it and libcudart.so.13 and libcupti.so.13 through
# its own rpath ($ORIGIN/../../nvidia/cu13/lib). Everything else it links (libstdc++,
# libgcc_s, libc) is in the base image. tests/container.rs checks both ways that this is the
# set: ldd and a training run in the rebuilt stage load nothing from outside it, and every
# file copied here is loaded.
FROM debian:bookworm-slim
RUN useradd --system --home /data hp && mkdir -p /data && chown hp /data
ARG TORCH_LIB=/opt/torch/lib/python3.11/site-packages/torch/lib
ARG CUDA_LIB=/opt/torch/lib/python3.11/site-packages/nvidia/cu13/lib
COPY --from=build ${TORCH_LIB}/libtorch_cpu.so ${TORCH_LIB}/libtorch_cpu.so
COPY --from=build ${TORCH_LIB}/libc10.so ${TORCH_LIB}/libc10.so
COPY --from=build ${TORCH_LIB}/libgomp.so.1 ${TORCH_LIB}/libgomp.so.1
COPY --from=build ${CUDA_LIB}/libcudart.so.13 ${CUDA_LIB}/libcudart.so.13
COPY --from=build ${CUDA_LIB}/libcupti.so.13 ${CUDA_LIB}/libcupti.so.13
COPY --from=build /usr/local/bin/human-perspective /usr/local/bin/human-perspective
USER hp
ENV HP_LISTEN=0.0.0.0:8080 HP_DATA_DIR=/data
EXPOSE 8080
VOLUME /data
# `healthcheck` GETs /healthz on HP_LISTEN's port (the image has no curl): 0 healthy, 1 not.
HEALTHCHECK --interval=30s --timeout=10s --start-period=20s --retries=3 \
    CMD ["/usr/local/bin/human-perspective", "healthcheck"]
ENTRYPOINT ["/usr/local/bin/human-perspective", "serve"]
