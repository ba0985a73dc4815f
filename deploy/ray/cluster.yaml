# A Ray cluster on your own machines for servocell sweeps (`ray up`, the
# "local" provider): every node runs deploy/Dockerfile's image in Docker
# and mounts the shared folder /shared (NFS or similar, the same on every
# node) at /data, where the shards write. The image runs as uid 1000, gid
# 100: /shared must be writable by one of them.
#
# The image: build it, push it to a registry every node can pull from, and
# put its name below in place of REGISTRY/servocell:0.1.0:
#
#   docker build -f deploy/Dockerfile -t REGISTRY/servocell:0.1.0 .
#   docker push REGISTRY/servocell:0.1.0
#
# (`pull_before_run: true` pulls it on every `ray up`. Without a registry,
# `docker save` the image, `docker load` it on every node, and set
# pull_before_run to false.)
#
#   ray up deploy/ray/cluster.yaml
#   ray exec deploy/ray/cluster.yaml -- python -m servocell.distributed --address auto \
#     --shards 32 --cpus-per-shard 2 --out /data/kim-physics -- \
#     sweep stereo --mode physics --starts 1 --angles 0:30:2 --types representatives \
#     --laws global-newton,global-gradient,local-newton,local-gradient
#   ray down deploy/ray/cluster.yaml
#
# (`--address auto`: join this cluster rather than start a local one.)
# Running the same `ray exec` again after a stop continues every shard.
cluster_name: servocell
provider:
  type: local
  head_ip: 10.0.0.10
  worker_ips: [10.0.0.11, 10.0.0.12, 10.0.0.13]
auth:
  ssh_user: ubuntu
  ssh_private_key: ~/.ssh/id_ed25519
# The local provider uses every listed worker.
min_workers: 3
max_workers: 3
docker:
  image: REGISTRY/servocell:0.1.0   # deploy/Dockerfile, pushed to a registry the nodes pull from
  container_name: servocell_ray
  pull_before_run: true             # false for an image loaded on every node by hand
  run_options:
    - --ulimit nofile=65536:65536
    - -v /shared:/data
head_start_ray_commands:
  - ray stop
  - ray start --head --port=6379 --num-cpus=0 --autoscaling-config=~/ray_bootstrap_config.yaml
worker_start_ray_commands:
  - ray stop
  - ray start --address=$RAY_HEAD_IP:6379
