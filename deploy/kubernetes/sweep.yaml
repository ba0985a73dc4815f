# A servocell sweep as a Kubernetes Indexed Job: pod K of `completions: N`
# runs `servocell ARGS --shard K/N --resume --out /data/<sweep>/shards/K`,
# with K = $JOB_COMPLETION_INDEX (numbered from 0, as --shard is). The
# shards write to a ReadWriteMany volume (pvc.yaml); merge.yaml merges
# them once the Job is complete:
#
#   kubectl apply -f deploy/kubernetes/pvc.yaml
#   kubectl apply -f deploy/kubernetes/sweep.yaml
#   kubectl wait --for=condition=complete --timeout=24h job/servocell-kim-physics
#   kubectl apply -f deploy/kubernetes/merge.yaml
#
# Keep N in `completions` and in the --shard argument equal. A pod that is
# evicted, preempted or deleted gets SIGTERM: servocell finishes the case
# under way, keeps every finished case in its journal and exits with 130;
# its replacement (backoffLimitPerIndex) passes --resume and redoes none.
apiVersion: batch/v1
kind: Job
metadata:
  name: servocell-kim-physics
spec:
  completionMode: Indexed
  completions: 64
  parallelism: 64
  backoffLimitPerIndex: 3
  maxFailedIndexes: 0
  template:
    spec:
      restartPolicy: Never
      # Longer than the longest case (a physics run takes seconds).
      terminationGracePeriodSeconds: 120
      containers:
        - name: shard
          image: servocell:0.1.0          # deploy/Dockerfile
          command: ["/bin/sh", "-c"]
          args:
            - >-
              exec servocell sweep stereo --mode physics --starts 1
              --angles 0:30:2 --types representatives
              --laws global-newton,global-gradient,local-newton,local-gradient
              --shard "$JOB_COMPLETION_INDEX/64" --resume
              --out "/data/kim-physics/shards/$JOB_COMPLETION_INDEX"
          env:
            # servocell's threads on the pod's CPUs.
            - name: RAYON_NUM_THREADS
              value: "2"
            - name: LP_NUM_THREADS
              value: "2"
          resources:
            requests: {cpu: "2", memory: 512Mi}
            limits: {cpu: "2", memory: 1Gi}
          volumeMounts:
            - {name: data, mountPath: /data}
      volumes:
        - name: data
          persistentVolumeClaim: {claimName: servocell-data}
