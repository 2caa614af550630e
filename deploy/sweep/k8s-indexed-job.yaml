# One point of an nncomp sweep per pod of a Kubernetes Indexed Job.
#
#   kubectl create configmap nncomp-sweep --from-file=sweep.toml=envelope.toml
#   # set completions to `nncomp sweep envelope.toml --count`, then:
#   kubectl apply -f deploy/sweep/k8s-indexed-job.yaml
#   # each pod prints its point's JSON line; collect and merge them:
#   for p in $(kubectl get pods -l job-name=nncomp-sweep -o name); do kubectl logs "$p"; done > pieces.jsonl
#   nncomp sweep envelope.toml --merge pieces.jsonl --out envelope.jsonl
#
# Kubernetes sets JOB_COMPLETION_INDEX in every pod of an Indexed Job, and
# `nncomp sweep` runs that point alone and prints its line (no --out).
# The image is yours: any image with the nncomp binary on its PATH (built
# with `cargo build --release`; it needs no iceoryx2 service for a sweep).
apiVersion: batch/v1
kind: Job
metadata:
  name: nncomp-sweep
spec:
  completionMode: Indexed
  completions: 192        # = nncomp sweep envelope.toml --count
  parallelism: 16
  backoffLimitPerIndex: 2
  template:
    spec:
      restartPolicy: Never
      containers:
        - name: point
          image: registry.example.com/nncomp:latest
          command: ["nncomp", "sweep", "/sweep/sweep.toml"]
          resources:
            requests: { cpu: "1", memory: "128Mi" }
            limits: { cpu: "1", memory: "256Mi" }
          volumeMounts:
            - { name: sweep, mountPath: /sweep, readOnly: true }
      volumes:
        - name: sweep
          configMap: { name: nncomp-sweep }
