# syntax=docker/dockerfile:1
# quadsim in a container: a Rust build stage, then a slim Debian runtime with only the binary.
#
#   docker build -f docker/Dockerfile -t quadsim .           # the build context is the repo root
#   docker run --rm -v quadsim-recordings:/data/recordings quadsim run --duration 10
#   docker run --rm quadsim sim --no-record \
#       /usr/share/quadsim/config/scenarios/seed_yaw.yaml
#
# Needs BuildKit (Docker's default builder since 23.0): the cache mounts below, and
# docker/Dockerfile.dockerignore, which keeps target/, .venv and recordings out of the context.

FROM rust:1.95-slim-bookworm AS build
WORKDIR /src
# What `cargo build` reads: the manifest and lock file, the sources (src/ and the workspace's
# core crate, crates/quadsim-core), the vendored RustDDS that `[patch.crates-io]` points at, the
# bench targets Cargo.toml declares, and the files the sources embed (config/default.yaml,
# msg/msg/Command.msg).
COPY Cargo.toml Cargo.lock ./
COPY src/ src/
COPY crates/ crates/
COPY vendor/ vendor/
COPY benches/ benches/
COPY config/ config/
COPY msg/ msg/
# The registry and target/ live in BuildKit caches, so a rebuild after a source change recompiles
# quadsim only. The binary leaves the cached target/ within the same step; its debug info is
# stripped (symbols stay, for backtraces).
RUN --mount=type=cache,target=/usr/local/cargo/registry,sharing=locked \
    --mount=type=cache,target=/usr/local/cargo/git,sharing=locked \
    --mount=type=cache,target=/src/target,sharing=locked \
    cargo build --release --locked \
    && install -D -m 0755 target/release/quadsim /out/quadsim \
    && strip --strip-debug /out/quadsim

FROM debian:bookworm-slim AS runtime
LABEL org.opencontainers.image.title="quadsim" \
      org.opencontainers.image.description="Quadcopter simulator: ROS 2 over DDS, MCAP recordings" \
      org.opencontainers.image.licenses="Apache-2.0"
# The binary needs only glibc and libgcc_s, both in the base image. An unprivileged user
# (quadsim, uid 10001) owns /data, where recordings go (record.dir is relative: /data/recordings).
RUN useradd --system --user-group --uid 10001 --home-dir /data --no-create-home \
        --shell /usr/sbin/nologin quadsim \
    && mkdir -p /data/recordings \
    && chown -R quadsim:quadsim /data
COPY --from=build /out/quadsim /usr/local/bin/quadsim
# Example configs and scenarios (the default config is embedded in the binary).
COPY config/ /usr/share/quadsim/config/
WORKDIR /data
USER 10001:10001
VOLUME ["/data/recordings"]
# quadsim is PID 1: it handles SIGTERM (docker stop) and SIGINT itself and finalizes the MCAP.
STOPSIGNAL SIGTERM
ENTRYPOINT ["quadsim"]
CMD ["run"]
