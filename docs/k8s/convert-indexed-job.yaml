# lasermix convert on Kubernetes: an Indexed Job runs one shard per pod (`--shard auto` reads the
# pod's JOB_COMPLETION_INDEX and LASERMIX_SHARDS, which must equal `completions`), all writing one
# cache on a shared ReadWriteMany volume; the merge Job joins the shard manifests afterwards.
#   kubectl apply -f docs/k8s/convert-indexed-job.yaml
#   kubectl wait --for=condition=complete job/lasermix-convert --timeout=24h
#   kubectl create -f docs/k8s/convert-merge-job.yaml
# Replace the image, the claim name and the paths with yours; keep `--jobs` equal to the pod's CPUs
# (tests/k8s_manifests.rs runs these commands as the pods would). A failed pod is retried by the Job
# (backoffLimitPerIndex); a retried shard skips the scans it finished.
apiVersion: batch/v1
kind: Job
metadata:
  name: lasermix-convert
spec:
  completionMode: Indexed
  completions: 16
  parallelism: 16
  backoffLimitPerIndex: 2
  template:
    spec:
      restartPolicy: Never
      containers:
        - name: convert
          image: registry.example.com/lasermix:0.1.0
          command: ["lasermix", "convert", "/data/semantickitti", "--out", "/data/cache", "--shard", "auto", "--jobs", "2"]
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
