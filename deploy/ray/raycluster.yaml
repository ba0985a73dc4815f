# A Ray cluster on Kubernetes for servocell sweeps (KubeRay operator >= 1.1,
# ray.io/v1, on Kubernetes >= 1.29 like deploy/kubernetes/): every pod runs
# deploy/Dockerfile's image (Ray 2.61, the servocell binary and Python
# package), pushed to a registry your nodes pull from (replace
# REGISTRY/servocell:0.1.0 below), and mounts the ReadWriteMany volume of
# deploy/kubernetes/pvc.yaml at /data, where the shards write.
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
#
# The worker group autoscales (enableInTreeAutoscaling: KubeRay adds Ray's
# autoscaler beside the head): from minReplicas to maxReplicas workers as
# the driver's shard tasks ask for CPUs (64 shards x 2 CPUs = 16 pods of 8
# CPUs), back to minReplicas once they have been idle for
# idleTimeoutSeconds.
apiVersion: ray.io/v1
kind: RayCluster
metadata:
  name: servocell
spec:
  rayVersion: "2.61.0"
  enableInTreeAutoscaling: true
  autoscalerOptions:
    upscalingMode: Default
    idleTimeoutSeconds: 120
  headGroupSpec:
    rayStartParams:
      num-cpus: "0"          # the head runs the driver, not shards
    template:
      spec:
        # The image's user `ray` (uid 1000, gid 100); fsGroup makes the
        # volume writable for it.
        securityContext:
          runAsNonRoot: true
          runAsUser: 1000
          runAsGroup: 100
          fsGroup: 100
          fsGroupChangePolicy: OnRootMismatch
        containers:
          - name: ray-head
            image: REGISTRY/servocell:0.1.0   # deploy/Dockerfile, pushed to your registry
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
      replicas: 1
      minReplicas: 0
      maxReplicas: 16
      rayStartParams: {}
      template:
        spec:
          # A shard on a worker pod that goes away stops mid-case; the
          # driver submits it again with --resume, and its journal (on
          # /data) keeps every case it finished.
          securityContext:
            runAsNonRoot: true
            runAsUser: 1000
            runAsGroup: 100
            fsGroup: 100
            fsGroupChangePolicy: OnRootMismatch
          containers:
            - name: ray-worker
              image: REGISTRY/servocell:0.1.0   # deploy/Dockerfile, pushed to your registry
              resources:
                requests: {cpu: "8", memory: 8Gi}
                limits: {cpu: "8", memory: 8Gi}
              volumeMounts:
                - {name: data, mountPath: /data}
          volumes:
            - name: data
              persistentVolumeClaim: {claimName: servocell-data}
