# Step 0: the volume every pod of the run mounts at /data: the input meshes (/data/meshes, copied
# in through debug-pod.yaml, see README.md) and the dataset (/data/out).
# kubectl apply -f pvc.yaml
apiVersion: v1
kind: PersistentVolumeClaim
metadata:
  name: gen-dataset-data            # the claimName of every manifest here
spec:
  # ReadWriteMany: the 8 rank pods, on any nodes, write their own files into one folder at once
  # (and the plan's absolute input paths must be the same in every pod). Block storage
  # (ReadWriteOnce) cannot do that; a file system can: NFS, CephFS, a cloud file store.
  accessModes: ["ReadWriteMany"]
  # Which storage provides it. Left out, the cluster's default class is used, which is often
  # ReadWriteOnce only (the claim then stays Pending): name a class that offers ReadWriteMany,
  # from `kubectl get storageclass`. For a PersistentVolume an administrator made by hand, set
  # storageClassName: "" (no dynamic provisioning) and, if needed, volumeName.
  # storageClassName: nfs-client
  resources:
    requests:
      # The inputs plus the dataset. The dataset's size depends on the depth, the shapes and the
      # optional outputs (surface points, samples, views): run a few shapes with the same
      # settings, divide `du -s` of OUT by the shapes, multiply by the dataset's shapes, and add
      # a margin. Some storage grows a claim later (allowVolumeExpansion), much does not.
      storage: 500Gi
