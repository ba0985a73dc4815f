# One image for every deployment in deploy/: Ray 2.61 (Python 3.11, Ubuntu),
# the servocell binary at /usr/local/bin/servocell, the servocell Python
# package (for servocell.distributed on a Ray cluster), and the system
# libraries the binary needs at run time (Mesa's EGL and llvmpipe for the
# CPU renderer, fontconfig and DejaVu for the plots).
#
#   docker build -f deploy/Dockerfile -t servocell:0.1.0 .     # from the repository root
#
# The build stage is the same Ray image, so the binary and the Python
# extension link against the glibc they run with.
FROM rayproject/ray:2.61.0-py311-cpu AS build
USER root
RUN apt-get update -qq \
 && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends \
      build-essential curl ca-certificates pkg-config libfontconfig1-dev libfreetype-dev \
 && rm -rf /var/lib/apt/lists/*
ENV RUSTUP_HOME=/opt/rustup CARGO_HOME=/opt/cargo PATH=/opt/cargo/bin:$PATH
RUN curl -sSf https://sh.rustup.rs | sh -s -- -y --profile minimal --default-toolchain 1.95.0
WORKDIR /src
COPY . .
RUN cargo build --release --locked --bin servocell \
 && python -m pip install --no-cache-dir "maturin>=1.16,<2" \
 && python -m pip wheel --no-deps --wheel-dir /wheels ./python

FROM rayproject/ray:2.61.0-py311-cpu
USER root
RUN apt-get update -qq \
 && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends \
      libegl1 libegl-mesa0 libgl1-mesa-dri libfontconfig1 fonts-dejavu-core \
 && rm -rf /var/lib/apt/lists/*
COPY --from=build /src/target/release/servocell /usr/local/bin/servocell
COPY --from=build /wheels /wheels
RUN python -m pip install --no-cache-dir /wheels/*.whl && rm -rf /wheels
# The scenario files, for sweeps that name one with --scenario (the
# built-in default and the shipped arm are compiled into the binary).
COPY --from=build /src/assets /opt/servocell/assets
ENV SERVOCELL_BIN=/usr/local/bin/servocell
USER ray
WORKDIR /home/ray
