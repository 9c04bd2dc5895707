# Step 3, after job/gen-dataset is complete: check every rank and write /data/out/manifest.json.
# kubectl apply -f finalize-job.yaml
apiVersion: batch/v1
kind: Job
metadata:
  name: gen-dataset-finalize
spec:
  backoffLimit: 1
  template:
    spec:
      restartPolicy: Never
      containers:
        - name: finalize
          image: registry.example.com/gen-dataset:0.1.0
          args: ["finalize", "/data/out"]
          volumeMounts:
            - { name: data, mountPath: /data }
      volumes:
        - name: data
          persistentVolumeClaim: { claimName: gen-dataset-data }
