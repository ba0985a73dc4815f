# A Ray cluster on Kubernetes for servocell sweeps (KubeRay operator 1.x,
# ray.io/v1): every pod runs deploy/Dockerfile's image (Ray 2.61, the
# servocell binary and Python package) and mounts the ReadWriteMany volume
# of deploy/kubernetes/pvc.yaml at /data, where the shards write.
#
#   kubectl apply -f deploy/kubernetes/pvc.yaml -f deploy/ray/raycluster.yaml
#   kubectl port-forward svc/servocell-head-svc 8265:8265 &
#   ray job submit --address http://localhost:8265 -- \
#     python -m servocell.distributed --shards 64 --cpus-per-shard 2 --out /data/kim-physics -- \
#     sweep stereo --mode physics --starts 1 --angles 0:30:2 --types representatives \
#     --laws global-newton,global-gradient,local-newton,local-gradient
#
# The driver runs on the head as a Ray job (RAY_ADDRESS is set there, so it
# joins this cluster), submits one task per shard and writes the merged
# report to /data/kim-physics. Submitting the same job again after a stop
# continues every shard.
apiVersion: ray.io/v1
kind: RayCluster
metadata:
  name: servocell
spec:
  rayVersion: "2.61.0"
  headGroupSpec:
    rayStartParams:
      num-cpus: "0"          # the head runs the driver, not shards
    template:
      spec:
        containers:
          - name: ray-head
            image: servocell:0.1.0
            ports:
              - {containerPort: 6379, name: gcs-server}
              - {containerPort: 8265, name: dashboard}
              - {containerPort: 10001, name: client}
            resources:
              requests: {cpu: "1", memory: 2Gi}
              limits: {cpu: "1", memory: 2Gi}
            volumeMounts:
              - {name: data, mountPath: /data}
        volumes:
          - name: data
            persistentVolumeClaim: {claimName: servocell-data}
  workerGroupSpecs:
    - groupName: cpu
      replicas: 16
      minReplicas: 1
      maxReplicas: 64
      rayStartParams: {}
      template:
        spec:
          # A shard on a worker pod that goes away stops mid-case; the
          # driver submits it again with --resume, and its journal (on
          # /data) keeps every case it finished.
          containers:
            - name: ray-worker
              image: servocell:0.1.0
              resources:
                requests: {cpu: "8", memory: 8Gi}
                limits: {cpu: "8", memory: 8Gi}
              volumeMounts:
                - {name: data, mountPath: /data}
          volumes:
            - name: data
              persistentVolumeClaim: {claimName: servocell-data}
