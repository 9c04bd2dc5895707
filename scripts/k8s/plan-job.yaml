# Step 1 of a gen-dataset run on Kubernetes: write /data/out/plan.json once (the sorted shape
# list with absolute paths, sizes and costs, the parameters, the world size).
# kubectl apply -f plan-job.yaml && kubectl wait --for=condition=complete job/gen-dataset-plan
apiVersion: batch/v1
kind: Job
metadata:
  name: gen-dataset-plan
spec:
  backoffLimit: 2                    # up to 2 retries (3 pods) before the Job is marked Failed
  template:
    spec:
      restartPolicy: Never           # a failed pod is replaced by a new one (counted above), not restarted in place
      securityContext:
        runAsNonRoot: true           # the kubelet refuses to start a container that would run as uid 0
        runAsUser: 10001             # the image's USER 10001:10001 (Containerfile), stated here too
        runAsGroup: 10001
        # Group 10001 is added to the processes, and where the volume supports it the kubelet
        # makes the volume's files group 10001 and group-writable when mounting it, so uid 10001
        # can write /data. Block-backed volumes and CSI drivers with fsGroupPolicy File apply it;
        # NFS, and CSI drivers with the default policy on a ReadWriteMany claim, do not: make
        # that export writable by uid or gid 10001 (chown on the server, or the provisioner's
        # uid/gid options).
        fsGroup: 10001
        # Change ownership only when the volume's root is not yet 10001 and writable: the default
        # (Always) walks every file of the dataset at each pod start.
        fsGroupChangePolicy: OnRootMismatch
        seccompProfile: { type: RuntimeDefault }   # the runtime's default syscall filter
      containers:
        - name: plan
          image: registry.example.com/gen-dataset:0.1.0   # built from Containerfile (README.md here)
          # The image's entrypoint is gen-dataset: these are its arguments. --world 8 equals
          # completions, parallelism and run --world in indexed-job.yaml.
          args: ["plan", "--input", "/data/meshes", "--depth", "9", "--output", "/data/out", "--world", "8"]
          securityContext:
            allowPrivilegeEscalation: false   # no setuid gains (Pod Security "restricted")
            capabilities: { drop: ["ALL"] }
          volumeMounts:
            - { name: data, mountPath: /data }   # the same path in every pod: plan.json's paths hold everywhere
      volumes:
        - name: data
          persistentVolumeClaim: { claimName: gen-dataset-data }   # pvc.yaml: ReadWriteMany
