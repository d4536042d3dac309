# The Calor daemon and command line, from a binary built on the host:
#
#   cargo build --release
#   deploy/docker/build.sh [--gpu] [TAG]      # stages the binary and scenes, runs docker build
#
# ENTRYPOINT runs `calor` as the owner of the folder the command writes to
# (entrypoint.sh: the daemon as `calor`, uid 10001, on its state volume; a
# run as the owner of its --out mount); the default command serves the coupling service on
# 0.0.0.0:50051 with its state (saved domains, batch results) on the volume
# /var/lib/calor. Any other `calor` command line replaces it:
#
#   docker run -d --name calor -p 50051:50051 -v calor-state:/var/lib/calor calor
#   mkdir -p out && docker run --rm -v "$PWD/out:/out" calor run /usr/share/calor/scenes/seed-cube.toml --out /out/seed-cube
#
# GPU=1 adds the Vulkan loader; the NVIDIA container toolkit then mounts the
# driver and its Vulkan ICD into the container (docker run --gpus all), which
# it does only with the graphics capability, set below.
ARG BASE=debian:bookworm-slim
FROM ${BASE}
ARG GPU=0
RUN set -eux; \
    apt-get update; \
    apt-get install -y --no-install-recommends libhdf5-103-1 ca-certificates; \
    if [ "$GPU" = 1 ]; then apt-get install -y --no-install-recommends libvulkan1; fi; \
    rm -rf /var/lib/apt/lists/*; \
    useradd --system --uid 10001 --user-group --home-dir /var/lib/calor --no-create-home calor; \
    install -d -o calor -g calor -m 0750 /var/lib/calor
ENV NVIDIA_VISIBLE_DEVICES=all \
    NVIDIA_DRIVER_CAPABILITIES=compute,graphics \
    RUST_LOG=calor=info
COPY calor /usr/local/bin/calor
COPY scenes/ /usr/share/calor/scenes/
COPY entrypoint.sh /usr/local/bin/calor-entrypoint
WORKDIR /var/lib/calor
VOLUME ["/var/lib/calor"]
EXPOSE 50051 9464
# SIGTERM: health turns NOT_SERVING, running steps finish, every domain is
# saved to --state-dir; give `docker stop` time for large domains (-t 120).
STOPSIGNAL SIGTERM
HEALTHCHECK --interval=10s --timeout=5s --start-period=5s --retries=3 \
    CMD ["calor", "health", "--address", "127.0.0.1:50051", "--timeout", "4"]
ENTRYPOINT ["/usr/local/bin/calor-entrypoint"]
CMD ["serve", "--listen", "0.0.0.0:50051", "--state-dir", "/var/lib/calor/domains", "--batch-dir", "/var/lib/calor/batch", "--drain", "1", "--metrics", "0.0.0.0:9464"]
