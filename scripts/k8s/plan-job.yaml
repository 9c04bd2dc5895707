# Step 1 of a gen-dataset run on Kubernetes: write /data/out/plan.json once.
# kubectl apply -f plan-job.yaml && kubectl wait --for=condition=complete job/gen-dataset-plan
apiVersion: batch/v1
kind: Job
metadata:
  name: gen-dataset-plan
spec:
  backoffLimit: 2
  template:
    spec:
      restartPolicy: Never
      containers:
        - name: plan
          image: registry.example.com/gen-dataset:0.1.0   # built from Containerfile (README.md here)
          args: ["plan", "--input", "/data/meshes", "--depth", "9", "--output", "/data/out", "--world", "8"]
          volumeMounts:
            - { name: data, mountPath: /data }
      volumes:
        - name: data
          persistentVolumeClaim: { claimName: gen-dataset-data }   # ReadWriteMany (NFS, CephFS, ...)
