# The merge step of deploy/kubernetes/sweep.yaml, applied once that Job is
# complete: `servocell report` joins the 64 shards' journals into the files
# one process writes (physics_results.csv, summary.md, physics.png) in
# /data/kim-physics, refusing shards of different parameters, a case given
# twice and missing cases.
apiVersion: batch/v1
kind: Job
metadata:
  name: servocell-kim-physics-report
spec:
  backoffLimit: 0
  template:
    spec:
      restartPolicy: Never
      containers:
        - name: report
          image: servocell:0.1.0
          command: ["/bin/sh", "-c"]
          args:
            - exec servocell report /data/kim-physics/shards/* --out /data/kim-physics
          resources:
            requests: {cpu: "1", memory: 256Mi}
          volumeMounts:
            - {name: data, mountPath: /data}
      volumes:
        - name: data
          persistentVolumeClaim: {claimName: servocell-data}
