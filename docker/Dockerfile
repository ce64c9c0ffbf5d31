# syntax=docker/dockerfile:1
# quadsim in a container: a Rust build stage, then a runtime stage FROM scratch that holds only
# the static, debug-stripped binary, the example configs and scenarios, and the runtime user.
#
#   docker build -f docker/Dockerfile -t quadsim .           # the build context is the repo root
#   docker run --rm -v quadsim-recordings:/data/recordings quadsim run --duration 10
#   docker run --rm quadsim sim --no-record \
#       /usr/share/quadsim/config/scenarios/seed_yaw.yaml
#
# Offline (what tests/containers does): `cargo vendor docker/offline/cargo-vendor` on the host,
# then --build-arg CARGO_OFFLINE=1: cargo builds with --offline from exactly Cargo.lock, with the
# crates.io sources taken from that directory.
#
# Needs BuildKit (Docker's default builder since 23.0) or podman/buildah: the RUN mounts below,
# and docker/Dockerfile.dockerignore, which keeps target/, .venv and recordings out of the context.

FROM rust:1.95-slim-bookworm AS build
# 1: the crates.io sources come from docker/offline/cargo-vendor (cargo vendor), no network.
ARG CARGO_OFFLINE=0
WORKDIR /src
# What cargo reads: the manifest and lock file, the sources (src/ and the workspace's core crate,
# crates/quadsim-core), the vendored patches that `[patch.crates-io]` points at, the bench
# targets and the one `[[test]]` Cargo.toml declares (cargo parses their paths even when it
# builds neither), and the files the sources embed (config/default.yaml, msg/msg/Command.msg).
COPY Cargo.toml Cargo.lock ./
COPY src/ src/
COPY crates/ crates/
COPY vendor/ vendor/
COPY benches/ benches/
COPY tests/node_cli.rs tests/node_cli.rs
COPY config/ config/
COPY msg/ msg/
# The cargo registry and target/ live in cache mounts, so a rebuild after a source change
# recompiles quadsim only. The binary is linked statically (glibc's crt-static; --target keeps
# build scripts and proc macros dynamic) so the runtime stage needs no libraries. It leaves the
# cached target/ within the same step; its debug info is stripped (symbols stay, for backtraces).
# The runtime user and its /data are made here too: the runtime stage has no shell.
RUN --mount=type=bind,source=docker/offline,target=/offline \
    --mount=type=cache,target=/usr/local/cargo/registry,sharing=locked \
    --mount=type=cache,target=/usr/local/cargo/git,sharing=locked \
    --mount=type=cache,target=/src/target,sharing=locked \
    set -eu; \
    if [ "$CARGO_OFFLINE" = 1 ]; then \
        set -- --offline --config 'source.crates-io.replace-with="vendored"' \
            --config 'source.vendored.directory="/offline/cargo-vendor"'; \
    else \
        set --; \
    fi; \
    RUSTFLAGS='-C target-feature=+crt-static' \
        cargo build --release --locked "$@" --target x86_64-unknown-linux-gnu; \
    install -D -m 0755 target/x86_64-unknown-linux-gnu/release/quadsim \
        /out/root/usr/local/bin/quadsim; \
    strip --strip-debug /out/root/usr/local/bin/quadsim; \
    mkdir -p /out/root/etc /out/data/recordings; \
    echo 'quadsim:x:10001:10001:quadsim:/data:/usr/sbin/nologin' > /out/root/etc/passwd; \
    echo 'quadsim:x:10001:' > /out/root/etc/group

FROM scratch AS runtime
LABEL org.opencontainers.image.title="quadsim" \
      org.opencontainers.image.description="Quadcopter simulator: ROS 2 over DDS, MCAP recordings" \
      org.opencontainers.image.licenses="Apache-2.0"
# The binary (static: no libraries), /etc/passwd and /etc/group with the unprivileged user
# quadsim (uid 10001), which owns /data, where recordings go (record.dir is relative:
# /data/recordings).
COPY --from=build /out/root/ /
COPY --from=build --chown=10001:10001 /out/data/ /data/
# Example configs and scenarios (the default config is embedded in the binary).
COPY config/ /usr/share/quadsim/config/
WORKDIR /data
USER 10001:10001
VOLUME ["/data/recordings"]
# quadsim is PID 1: it handles SIGTERM (docker stop) and SIGINT itself and finalizes the MCAP.
STOPSIGNAL SIGTERM
ENTRYPOINT ["/usr/local/bin/quadsim"]
CMD ["run"]
