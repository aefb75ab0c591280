# syntax=docker/dockerfile:1
# weldforce service image: multi-stage build, small Debian runtime, non-root user,
# the SQLite database on a volume, a health check on /readyz.
#
#   docker build -t weldforce .
#   docker run --rm -v weldforce-data:/data weldforce token create --scope admin
#   docker run -d -p 8080:8080 -v weldforce-data:/data --name weldforce weldforce

FROM rust:1.95-slim-bookworm AS build
WORKDIR /src
COPY Cargo.toml Cargo.lock build.rs ./
COPY src ./src
COPY migrations ./migrations
COPY benches ./benches
COPY tests ./tests
COPY openapi.yaml ./
# SQLite is compiled in (libsqlite3-sys bundled); the image needs no system SQLite.
ENV CARGO_PROFILE_RELEASE_DEBUG=false \
    CARGO_PROFILE_RELEASE_STRIP=true \
    CARGO_PROFILE_RELEASE_INCREMENTAL=false
RUN --mount=type=cache,target=/usr/local/cargo/registry \
    --mount=type=cache,target=/src/target \
    cargo build --release --locked --bin weldforce \
    && install -m 0755 target/release/weldforce /usr/local/bin/weldforce

FROM debian:bookworm-slim AS runtime
RUN groupadd --system --gid 10001 weldforce \
    && useradd --system --uid 10001 --gid weldforce --home-dir /data --shell /usr/sbin/nologin weldforce \
    && mkdir -p /data && chown weldforce:weldforce /data
COPY --from=build /usr/local/bin/weldforce /usr/local/bin/weldforce
USER weldforce:weldforce
WORKDIR /data
VOLUME ["/data"]
ENV WELDFORCE_LISTEN=0.0.0.0:8080 \
    WELDFORCE_DATABASE=/data/weldforce.db \
    WELDFORCE_LOG_FORMAT=json \
    RUST_LOG=info
EXPOSE 8080
# No curl in the image: bash's /dev/tcp asks /readyz and expects "200".
HEALTHCHECK --interval=15s --timeout=3s --start-period=10s --retries=3 \
    CMD ["bash", "-c", "exec 3<>/dev/tcp/127.0.0.1/8080 && printf 'GET /readyz HTTP/1.0\\r\\nHost: localhost\\r\\n\\r\\n' >&3 && head -n 1 <&3 | grep -q ' 200 '"]
STOPSIGNAL SIGTERM
ENTRYPOINT ["weldforce"]
CMD ["serve"]
