# The volume every shard writes its journal to and the merge reads. It must
# be ReadWriteMany, since the shards run on many nodes at once: set
# storageClassName to a class of your cluster that provides ReadWriteMany
# volumes (`kubectl get storageclass`; e.g. an NFS, CephFS, Amazon EFS,
# Azure Files or GKE Filestore class). The cluster's default class is rarely
# one: a ReadWriteOnce volume leaves the PVC Pending or the pods unable to
# mount it. The pods run as uid 1000, gid 100 (fsGroup 100): NFS-like
# volumes that ignore fsGroup must be writable by that uid or gid. A
# sweep's journals are small (about 300 bytes per case).
apiVersion: v1
kind: PersistentVolumeClaim
metadata:
  name: servocell-data
spec:
  storageClassName: STORAGE_CLASS   # placeholder: a ReadWriteMany class of your cluster
  accessModes: [ReadWriteMany]
  resources:
    requests:
      storage: 1Gi
