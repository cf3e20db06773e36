# The torpa image: `docker build -t torpa .`, then `docker run --rm -v $PWD/out:/data torpa batch …`.
# Build stage: the Rust toolchain and GDAL's headers; runtime stage: a slim Debian with GDAL's
# runtime library (which brings the ~110 shared libraries torpa-etl links; torpa, which runs it
# for `torpa tracks`, links none of them) and the CA store
# the HTTPS fetch verifies against. A test (tests/e2e/container.rs) checks that every library
# `ldd torpa-etl` names comes from a package the runtime stage installs. The default configuration
# is embedded in the binary: no checkout is needed at run time.
FROM rust:1.95-slim-bookworm AS build
RUN apt-get update \
 && apt-get install -y --no-install-recommends libgdal-dev pkg-config \
 && rm -rf /var/lib/apt/lists/*
WORKDIR /src
COPY . .
ENV CARGO_INCREMENTAL=0
RUN cargo build --release --locked -p torpa --bin torpa --bin torpa-etl

FROM debian:bookworm-slim AS runtime
RUN apt-get update \
 && apt-get install -y --no-install-recommends libgdal32 ca-certificates \
 && rm -rf /var/lib/apt/lists/*
RUN useradd --system --uid 10001 --home-dir /data --shell /usr/sbin/nologin torpa \
 && mkdir -p /data && chown torpa /data
COPY --from=build /src/target/release/torpa /src/target/release/torpa-etl /usr/local/bin/
# The region configs the nightly's tracks step reads (deploy/).
COPY config/regions /etc/torpa/regions
USER 10001
WORKDIR /data
ENTRYPOINT ["/usr/local/bin/torpa"]
CMD ["--help"]
