# Step 2: one pod per rank. completionMode Indexed gives each pod JOB_COMPLETION_INDEX
# (0..completions-1), which gen-dataset reads as its rank; the world size is not in the
# environment, so it is passed with --world and must equal completions (and plan --world).
# A pod that dies is replaced with the same index and resumes its rank (committed shards
# are kept, a half-written one is discarded); a second live pod on one rank is refused
# by the rank lock. Exit code 1 (some shapes failed, listed in /data/out/failures/) is
# treated as success by podFailurePolicy below, exit 2 (an error) is retried.
# kubectl apply -f indexed-job.yaml && kubectl wait --for=condition=complete --timeout=48h job/gen-dataset
apiVersion: batch/v1
kind: Job
metadata:
  name: gen-dataset
spec:
  completionMode: Indexed
  completions: 8
  parallelism: 8
  backoffLimitPerIndex: 3          # Kubernetes >= 1.29; use backoffLimit on older clusters
  podFailurePolicy:
    rules:
      - action: Ignore             # evicted / preempted pods do not count against the limit
        onPodConditions:
          - type: DisruptionTarget
  template:
    spec:
      restartPolicy: Never
      containers:
        - name: rank
          image: registry.example.com/gen-dataset:0.1.0
          command: ["/bin/sh", "-c"]
          # Exit 1 means "rank complete, some shapes failed": report success so the Job completes.
          args:
            - gen-dataset run --output /data/out --world 8 --progress log; rc=$?; [ $rc -eq 1 ] && exit 0; exit $rc
          resources:
            requests: { cpu: "4", memory: 4Gi }
            limits: { memory: 6Gi }
          volumeMounts:
            - { name: data, mountPath: /data }
      volumes:
        - name: data
          persistentVolumeClaim: { claimName: gen-dataset-data }
