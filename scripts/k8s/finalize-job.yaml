# Step 3, after job/gen-dataset is complete: check every rank and write /data/out/manifest.json.
# finalize refuses (exit non-zero, the pod fails) unless every rank has its completion marker and
# the dataset is consistent, and while a rank still runs; run it again after a rerun of failed
# shapes to fold them in (docs/DISTRIBUTED.md, "Finalize"). Delete the old Job first: a Job's
# pod template cannot be changed, and a completed Job with this name is not run again.
# kubectl apply -f finalize-job.yaml && kubectl wait --for=condition=complete job/gen-dataset-finalize
apiVersion: batch/v1
kind: Job
metadata:
  name: gen-dataset-finalize
spec:
  backoffLimit: 1                    # one retry (2 pods) before the Job is marked Failed
  template:
    spec:
      restartPolicy: Never
      securityContext:               # the image's user and the volume's group: see plan-job.yaml
        runAsNonRoot: true
        runAsUser: 10001
        runAsGroup: 10001
        fsGroup: 10001
        fsGroupChangePolicy: OnRootMismatch
        seccompProfile: { type: RuntimeDefault }
      containers:
        - name: finalize
          image: registry.example.com/gen-dataset:0.1.0
          args: ["finalize", "/data/out"]   # the entrypoint gen-dataset's arguments
          securityContext:
            allowPrivilegeEscalation: false
            capabilities: { drop: ["ALL"] }
          volumeMounts:
            - { name: data, mountPath: /data }
      volumes:
        - name: data
          persistentVolumeClaim: { claimName: gen-dataset-data }   # pvc.yaml: ReadWriteMany
