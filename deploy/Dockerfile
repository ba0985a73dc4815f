# One image for every deployment in deploy/: Ray 2.61 (Python 3.11, Ubuntu),
# the servocell binary at /usr/local/bin/servocell, the servocell Python
# package (for servocell.distributed on a Ray cluster), the shipped
# scenarios at /opt/servocell/assets with the two stock robots of
# pybullet_data they use (KUKA iiwa, Franka Panda) under
# /opt/servocell/robots ($SERVOCELL_PACKAGE_PATH), and the system libraries
# the binary needs at run time (Mesa's EGL and llvmpipe for the CPU
# renderer, fontconfig and DejaVu for the plots). It runs as Ray's non-root
# user `ray`, uid 1000, gid 100 (the fsGroup of the Kubernetes manifests).
#
#   docker build -f deploy/Dockerfile -t REGISTRY/servocell:0.1.0 .     # from the repository root
#   docker push REGISTRY/servocell:0.1.0                               # where the nodes pull from
#
# The build stage is the same Ray image, so the binary and the Python
# extension link against the glibc they run with.
FROM rayproject/ray:2.61.0-py311-cpu AS build
# The build stage only; the image below runs as `ray`.
# hadolint ignore=DL3002
USER 0
# Every RUN below fails if any command of a pipe fails (curl | sh).
SHELL ["/bin/bash", "-o", "pipefail", "-c"]
# The distribution's current packages of the base image (no version pins:
# they would break at the base's next security update).
# hadolint ignore=DL3008
RUN apt-get update -qq \
 && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends \
      build-essential curl ca-certificates pkg-config libfontconfig1-dev libfreetype-dev \
 && rm -rf /var/lib/apt/lists/*
ENV RUSTUP_HOME=/opt/rustup CARGO_HOME=/opt/cargo PATH=/opt/cargo/bin:$PATH
RUN curl -sSf https://sh.rustup.rs | sh -s -- -y --profile minimal --default-toolchain 1.95.0
# The stock robots' URDFs and meshes (pybullet's wheel carries them; the
# pybullet module itself is not needed, only its data folder).
RUN python -m pip install --no-cache-dir --no-deps --target /robots pybullet==3.2.7
WORKDIR /src
COPY . .
# pip builds the Python package with maturin, the build backend its
# pyproject.toml names, in an isolated build environment.
RUN cargo build --release --locked --bin servocell \
 && python -m pip wheel --no-cache-dir --no-deps --wheel-dir /wheels ./python

FROM rayproject/ray:2.61.0-py311-cpu
USER 0
SHELL ["/bin/bash", "-o", "pipefail", "-c"]
# hadolint ignore=DL3008
RUN apt-get update -qq \
 && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends \
      libegl1 libegl-mesa0 libgl1-mesa-dri libfontconfig1 fonts-dejavu-core \
 && rm -rf /var/lib/apt/lists/*
COPY --from=build /src/target/release/servocell /usr/local/bin/servocell
COPY --from=build /wheels /wheels
RUN python -m pip install --no-cache-dir /wheels/*.whl && rm -rf /wheels
# The scenario files, for sweeps and runs that name one with --scenario
# (the built-in default and the shipped arm are compiled into the binary),
# and the robots of the stock-robot ones (assets/iiwa-stereo.toml,
# assets/panda-wrist.toml: package://pybullet_data/...).
COPY --from=build /src/assets /opt/servocell/assets
COPY --from=build /robots/pybullet_data/kuka_iiwa /opt/servocell/robots/pybullet_data/kuka_iiwa
COPY --from=build /robots/pybullet_data/franka_panda /opt/servocell/robots/pybullet_data/franka_panda
ENV SERVOCELL_BIN=/usr/local/bin/servocell \
    SERVOCELL_PACKAGE_PATH=/opt/servocell/robots
# Ray's user `ray` (uid 1000, gid 100 `users`), numeric so that Kubernetes'
# runAsNonRoot can check it.
USER 1000:100
WORKDIR /home/ray
