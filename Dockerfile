# The torpa image: `docker build -t torpa .`, then `docker run --rm -v $PWD/out:/data torpa batch …`.
# Without a registry (podman, buildah): a base made with mmdebstrap and binaries cargo built
# on the host, as tests/e2e/container.rs does:
#   mmdebstrap --variant=apt bookworm base.tar && podman import base.tar localhost/debian:bookworm
#   podman build --target prebuilt --build-arg RUNTIME_IMAGE=localhost/debian:bookworm -t torpa <context>
# where <context> holds this file, config/regions and target/release/{torpa,torpa-etl}.
# Build stage: the Rust toolchain and GDAL's headers; runtime stage: a slim Debian with GDAL's
# runtime library (which brings the ~110 shared libraries torpa-etl links; torpa, which runs it
# for `torpa tracks`, links none of them) and the CA store
# the HTTPS fetch verifies against. A test (tests/e2e/container.rs) checks that every library
# `ldd torpa-etl` names comes from a package the runtime stage installs. The default configuration
# is embedded in the binary: no checkout is needed at run time.
ARG RUNTIME_IMAGE=debian:bookworm-slim
FROM rust:1.95-slim-bookworm AS build
RUN apt-get update \
 && apt-get install -y --no-install-recommends libgdal-dev pkg-config \
 && rm -rf /var/lib/apt/lists/*
WORKDIR /src
COPY . .
ENV CARGO_INCREMENTAL=0
RUN cargo build --release --locked -p torpa --bin torpa --bin torpa-etl

FROM ${RUNTIME_IMAGE} AS runtime-base
RUN apt-get update \
 && apt-get install -y --no-install-recommends libgdal32 ca-certificates \
 && rm -rf /var/lib/apt/lists/*
RUN useradd --system --uid 10001 --home-dir /data --shell /usr/sbin/nologin torpa \
 && mkdir -p /data && chown torpa /data
# The region configs the nightly's tracks step reads (deploy/).
COPY config/regions /etc/torpa/regions
USER 10001
WORKDIR /data
ENTRYPOINT ["/usr/local/bin/torpa"]
CMD ["--help"]

# The host's binaries (podman build --target prebuilt; the context holds target/release/).
FROM runtime-base AS prebuilt
COPY target/release/torpa target/release/torpa-etl /usr/local/bin/

# The default: the binaries built in the build stage.
FROM runtime-base AS runtime
COPY --from=build /src/target/release/torpa /src/target/release/torpa-etl /usr/local/bin/
