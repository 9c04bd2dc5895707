# The gen-dataset image: the release binary (/usr/local/bin/gen-dataset, the entrypoint) and the
# Python reader from python/ (import gen_dataset; numpy and pyarrow) on a slim Debian.
# The Kubernetes manifests (scripts/k8s/) and the Slurm notes (docs/DISTRIBUTED.md) run it.
#
#   docker build -f Containerfile -t registry.example.com/gen-dataset:0.1.0 .
#   docker push registry.example.com/gen-dataset:0.1.0
#
# (podman and buildah take the same arguments.) It is not built by this repository's CI: no
# image registry is reachable from those machines. tests/container.rs checks the file's
# structure, assembles each stage's COPY context as a builder does and resolves the builder's with
# `cargo metadata --locked --offline`, pip-installs the reader's; scripts/ci/lint-containerfile.sh
# lints it with hadolint.

# 1. The release binary, built with the toolchain the project uses (Rust 1.95) and its
#    Cargo.lock. What cargo reads: the workspace's manifests and lock, the sources, the benches
#    its [[bench]] entries name, the demo meshes src/ includes (assets/), and the workspace
#    member python/native (the Python extension; cargo loads every member's manifest even to
#    build the binary alone, which does not compile that member).
FROM docker.io/library/rust:1.95-slim-trixie AS builder
WORKDIR /src
COPY Cargo.toml Cargo.lock ./
COPY src ./src
COPY benches ./benches
COPY assets ./assets
COPY python/native ./python/native
RUN cargo build --release --locked --bin gen-dataset \
 && install -D -m 0755 target/release/gen-dataset /out/gen-dataset

# 2. The Python reader in a virtual environment (numpy and pyarrow wheels from PyPI). There is
#    no Rust toolchain in this stage, so setuptools-rust (python/pyproject.toml's build backend)
#    says "can't find Rust compiler" and leaves out the optional extension gen_dataset._native:
#    the image has the reader alone, and gen_dataset.label() there says how to build it.
FROM docker.io/library/debian:trixie-slim AS reader
# Package versions are not pinned (DL3008): Debian replaces them in point releases, so pins
# break the build; the base image's release fixes what is installed.
# hadolint ignore=DL3008
RUN apt-get update \
 && apt-get install -y --no-install-recommends python3 python3-venv \
 && rm -rf /var/lib/apt/lists/*
COPY python /tmp/python
RUN python3 -m venv /opt/venv \
 && /opt/venv/bin/pip install --no-cache-dir /tmp/python

# 3. The runtime: Python without pip or compilers, the binary, the reader's venv.
FROM docker.io/library/debian:trixie-slim AS runtime
# Not pinned, as above.
# hadolint ignore=DL3008
RUN apt-get update \
 && apt-get install -y --no-install-recommends python3 \
 && rm -rf /var/lib/apt/lists/* \
 && groupadd --system --gid 10001 gen-dataset \
 && useradd --system --uid 10001 --gid 10001 --create-home --home-dir /home/gen-dataset gen-dataset
COPY --from=builder /out/gen-dataset /usr/local/bin/gen-dataset
COPY --from=reader /opt/venv /opt/venv
ENV PATH=/opt/venv/bin:$PATH
LABEL org.opencontainers.image.title="gen-dataset" \
      org.opencontainers.image.description="3PSDF training data (inside/outside/null labels, signed distances) from triangle meshes, and its Python reader" \
      org.opencontainers.image.version="0.1.0"
# uid and gid 10001: the manifests' securityContext (runAsUser, runAsGroup, fsGroup) names them.
USER 10001:10001
WORKDIR /home/gen-dataset
ENTRYPOINT ["gen-dataset"]
CMD ["--help"]
