# Step 2: one pod per rank, after job/gen-dataset-plan is complete. completionMode Indexed gives
# each pod JOB_COMPLETION_INDEX (0..completions-1), which gen-dataset reads as its rank; the world
# size is not in the environment, so it is passed with --world and must equal completions (and
# plan --world). A pod that fails is replaced with the same index and resumes its rank (committed
# shards are kept, a half-written one is discarded); a second live worker on one rank is refused
# by the rank lock.
# Kubernetes 1.29 or later (scripts/ci/validate-k8s.sh validates this file against 1.29 to 1.37):
# backoffLimitPerIndex and podReplacementPolicy are beta there, on by default (GA in 1.33 and
# 1.34); podFailurePolicy is beta to 1.30, GA from 1.31.
# kubectl apply -f indexed-job.yaml   (waiting for it: README.md here)
apiVersion: batch/v1
kind: Job
metadata:
  name: gen-dataset
spec:
  completionMode: Indexed            # pods numbered by JOB_COMPLETION_INDEX, one success per index
  completions: 8                     # the ranks 0..7: equals --world below and plan --world
  parallelism: 8                     # pods running at once (lower it to run fewer ranks at a time)
  # Up to 3 retries (4 pods) per index; an index that fails them all is listed in
  # .status.failedIndexes, the other indexes still run, and the Job ends with condition Failed
  # once every index has finished. Needs completionMode Indexed and restartPolicy Never.
  backoffLimitPerIndex: 3
  # Start a replacement pod only once the old pod has terminated (phase Failed), not as soon as
  # it is terminating: two pods of one index never run at once. A pod on a node that stopped
  # answering counts as terminated only once Kubernetes marks it Failed (the node returns, or it
  # is deleted or tainted out-of-service). Rank-lock takeover by a replacement pod relies on
  # this. With podFailurePolicy, Failed is the only value allowed and the default: stated here
  # so that removing the policy does not silently change it.
  podReplacementPolicy: Failed
  podFailurePolicy:
    rules:
      # Pods disrupted by the cluster (preemption, eviction, node drain, taint manager: the pod
      # condition DisruptionTarget, status "True") are replaced without counting against
      # backoffLimitPerIndex. Every other failure (exit 2, an OOM kill, a pod deleted by hand)
      # is counted: the default action when no rule matches.
      - action: Ignore
        onPodConditions:
          - type: DisruptionTarget
            status: "True"           # the condition's status to match; required by the schema
  template:
    spec:
      restartPolicy: Never           # a failed pod is replaced by a new pod (required by backoffLimitPerIndex)
      securityContext:               # the image's user and the volume's group: see plan-job.yaml
        runAsNonRoot: true
        runAsUser: 10001
        runAsGroup: 10001
        fsGroup: 10001
        fsGroupChangePolicy: OnRootMismatch   # not a walk over the whole dataset at every pod start
        seccompProfile: { type: RuntimeDefault }
      containers:
        - name: rank
          image: registry.example.com/gen-dataset:0.1.0
          # gen-dataset run exits 0 (every shape done), 1 (rank complete, some shapes failed and
          # listed in /data/out/failures/) or 2 (an error stopped the rank). The shell maps 1 to
          # 0 so that the pod succeeds and the index is complete (failed shapes are retried by a
          # later run, not by replacing the pod); 0 and 2 pass through, and 2 fails the pod,
          # which is replaced and resumes. The shell is PID 1 and has no SIGTERM handler, so it
          # ignores SIGTERM: a deleted or evicted pod is killed (SIGKILL) after
          # terminationGracePeriodSeconds (30 s by default), and its rank resumes like after kill -9.
          command: ["/bin/sh", "-c"]
          args:
            - gen-dataset run --output /data/out --world 8 --progress log; rc=$?; [ $rc -eq 1 ] && exit 0; exit $rc
          resources:
            requests: { cpu: "4", memory: 4Gi }   # what the scheduler reserves on a node
            limits: { memory: 6Gi }               # above it the container is OOM-killed (counted as a failure)
          securityContext:
            allowPrivilegeEscalation: false
            capabilities: { drop: ["ALL"] }
          volumeMounts:
            - { name: data, mountPath: /data }
      volumes:
        - name: data
          persistentVolumeClaim: { claimName: gen-dataset-data }   # pvc.yaml: ReadWriteMany
