# A servocell sweep as a Kubernetes Indexed Job (Kubernetes >= 1.29, for
# backoffLimitPerIndex and podFailurePolicy's FailIndex): pod K of
# `completions: N` runs `servocell ARGS --shard K/N --resume --out
# /data/<sweep>/shards/K`, with K = $JOB_COMPLETION_INDEX (numbered from 0,
# as --shard is). The shards write to the ReadWriteMany volume of pvc.yaml;
# merge.yaml merges them once the Job is complete (deploy/README.md,
# "Kubernetes Indexed Job", has the commands, and what to do after a
# failed Job).
#
# Replace REGISTRY/servocell:0.1.0 with the image of deploy/Dockerfile
# pushed to a registry your nodes pull from. Keep N in `completions` and in
# the --shard argument equal.
#
# A pod that is evicted, preempted or deleted gets SIGTERM: servocell
# finishes the case under way, keeps every finished case in its journal and
# exits with 130; its replacement passes --resume and redoes none. Such
# disruptions (the DisruptionTarget condition) do not count against the
# index's backoffLimitPerIndex; other failures do, up to 3 per index; a bad
# input (exit code 2) fails its index at once. A failed index does not stop
# the others: the Job then ends Failed, listing .status.failedIndexes.
apiVersion: batch/v1
kind: Job
metadata:
  name: servocell-kim-physics
spec:
  completionMode: Indexed
  completions: 64
  parallelism: 64
  backoffLimitPerIndex: 3
  podFailurePolicy:
    rules:
      # Evictions, preemptions, node drains: not the shard's fault.
      - action: Ignore
        onPodConditions:
          - type: DisruptionTarget
            status: "True"
      # servocell's exit code for a bad input: retrying cannot help.
      - action: FailIndex
        onExitCodes:
          containerName: shard
          operator: In
          values: [2]
  template:
    spec:
      restartPolicy: Never
      # Longer than the longest case (a physics run takes seconds).
      terminationGracePeriodSeconds: 120
      # The image's user `ray` (uid 1000, gid 100); fsGroup makes the volume
      # writable for it.
      securityContext:
        runAsNonRoot: true
        runAsUser: 1000
        runAsGroup: 100
        fsGroup: 100
        fsGroupChangePolicy: OnRootMismatch
      containers:
        - name: shard
          image: REGISTRY/servocell:0.1.0   # deploy/Dockerfile, pushed to your registry
          command: ["/bin/sh", "-c"]
          args:
            - >-
              exec /usr/local/bin/servocell sweep stereo --mode physics --starts 1
              --angles 0:30:2 --types representatives
              --laws global-newton,global-gradient,local-newton,local-gradient
              --shard "$JOB_COMPLETION_INDEX/64" --resume
              --out "/data/kim-physics/shards/$JOB_COMPLETION_INDEX"
          env:
            # servocell's rayon pool on the pod's CPUs (llvmpipe's threads
            # are left to servocell, which rasterises a sweep's windows on
            # its render thread).
            - name: RAYON_NUM_THREADS
              value: "2"
          securityContext:
            allowPrivilegeEscalation: false
            capabilities: {drop: [ALL]}
          resources:
            requests: {cpu: "2", memory: 512Mi}
            limits: {cpu: "2", memory: 1Gi}
          volumeMounts:
            - {name: data, mountPath: /data}
      volumes:
        - name: data
          persistentVolumeClaim: {claimName: servocell-data}
