# The volume every shard writes its journal to and the merge reads: it must
# be ReadWriteMany (NFS, CephFS, EFS, Filestore, ...), since the shards run
# on many nodes at once. A sweep's journals are small (about 300 bytes per
# case).
apiVersion: v1
kind: PersistentVolumeClaim
metadata:
  name: servocell-data
spec:
  accessModes: [ReadWriteMany]
  resources:
    requests:
      storage: 1Gi
