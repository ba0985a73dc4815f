# The merge step of deploy/kubernetes/sweep.yaml, applied once that Job is
# complete: `servocell report` joins the 64 shards' journals into the files
# one process writes (physics_results.csv, summary.md, physics.png) in
# /data/kim-physics, refusing shards of different parameters, a case given
# twice and missing cases (naming the shards). --overwrite: a merge run
# again replaces the merged files (only those; the journals stay). A Job
# runs once: to merge again, `kubectl delete job
# servocell-kim-physics-report` first, then apply this file again.
#
# Replace REGISTRY/servocell:0.1.0 as in sweep.yaml.
apiVersion: batch/v1
kind: Job
metadata:
  name: servocell-kim-physics-report
spec:
  backoffLimit: 0
  template:
    spec:
      restartPolicy: Never
      securityContext:
        runAsNonRoot: true
        runAsUser: 1000
        runAsGroup: 100
        fsGroup: 100
        fsGroupChangePolicy: OnRootMismatch
      containers:
        - name: report
          image: REGISTRY/servocell:0.1.0   # deploy/Dockerfile, pushed to your registry
          command: ["/bin/sh", "-c"]
          args:
            - exec /usr/local/bin/servocell report /data/kim-physics/shards/* --out /data/kim-physics --overwrite
          securityContext:
            allowPrivilegeEscalation: false
            capabilities: {drop: [ALL]}
          resources:
            requests: {cpu: "1", memory: 256Mi}
          volumeMounts:
            - {name: data, mountPath: /data}
      volumes:
        - name: data
          persistentVolumeClaim: {claimName: servocell-data}
