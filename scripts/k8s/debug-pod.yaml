# A pod that stays up with the volume mounted: copy the input meshes in (kubectl cp), run
# `gen-dataset status` or look at the files while the Jobs run. It does nothing by itself.
# kubectl apply -f debug-pod.yaml && kubectl wait --for=condition=Ready pod/gen-dataset-debug
# kubectl cp meshes gen-dataset-debug:/data/meshes        # needs tar in the image: Debian has it
# kubectl exec gen-dataset-debug -- gen-dataset status /data/out
# kubectl delete pod gen-dataset-debug                    # when done (the volume stays)
apiVersion: v1
kind: Pod
metadata:
  name: gen-dataset-debug
spec:
  restartPolicy: Never
  securityContext:                   # as in the Jobs: the image's user, the volume's group
    runAsNonRoot: true               # the kubelet refuses to start a container that would run as uid 0
    runAsUser: 10001                 # the image's USER (Containerfile)
    runAsGroup: 10001
    fsGroup: 10001                   # see plan-job.yaml
    fsGroupChangePolicy: OnRootMismatch
    seccompProfile: { type: RuntimeDefault }
  containers:
    - name: debug
      image: registry.example.com/gen-dataset:0.1.0
      # The image's entrypoint is gen-dataset; this pod runs a shell instead, which sleeps until
      # the pod is deleted (kubectl exec runs gen-dataset, sh, ls, du beside it). The shell is
      # PID 1, which ignores SIGTERM without a handler: the trap ends it at once on deletion.
      command: ["/bin/sh", "-c", "trap 'exit 0' TERM; sleep infinity & wait"]
      securityContext:
        allowPrivilegeEscalation: false
        capabilities: { drop: ["ALL"] }
      volumeMounts:
        - { name: data, mountPath: /data }
  volumes:
    - name: data
      persistentVolumeClaim: { claimName: gen-dataset-data }
