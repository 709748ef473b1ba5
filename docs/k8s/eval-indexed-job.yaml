# lasermix eval on Kubernetes: an Indexed Job runs one shard per pod (`--shard auto` reads the pod's
# JOB_COMPLETION_INDEX and LASERMIX_SHARDS, which must equal `completions`), each pod running the
# model over its share of the validation scans (ONNX Runtime in the image: `pip install
# onnxruntime`) into its own eval.shard-I-of-N.json of one folder on a shared ReadWriteMany volume;
# the merge Job adds the integer confusion matrices afterwards.
#   kubectl apply -f docs/k8s/eval-indexed-job.yaml
#   kubectl wait --for=condition=complete job/lasermix-eval --timeout=24h
#   kubectl create -f docs/k8s/eval-merge-job.yaml
# Replace the image, the claim name and the paths with yours; keep `--jobs` equal to the pod's CPUs
# (tests/k8s_manifests.rs runs these commands as the pods would). A failed pod is retried by the Job
# (backoffLimitPerIndex); a retried shard rewrites its own record only.
apiVersion: batch/v1
kind: Job
metadata:
  name: lasermix-eval
spec:
  completionMode: Indexed
  completions: 16
  parallelism: 16
  backoffLimitPerIndex: 2
  template:
    spec:
      restartPolicy: Never
      containers:
        - name: eval
          image: registry.example.com/lasermix:0.1.0
          command: ["lasermix", "eval", "/data/semantickitti", "--model", "/data/models/student.onnx", "--out", "/data/eval", "--shard", "auto", "--jobs", "2"]
          env:
            - name: LASERMIX_SHARDS
              value: "16"
          resources:
            requests:
              cpu: "2"
              memory: 2Gi
          volumeMounts:
            - name: data
              mountPath: /data
      volumes:
        - name: data
          persistentVolumeClaim:
            claimName: lidar-data
