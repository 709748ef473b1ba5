# lasermix mix on Kubernetes: an Indexed Job runs one shard per pod (`--shard auto` reads the pod's
# JOB_COMPLETION_INDEX and LASERMIX_SHARDS, which must equal `completions`), pair k to the pod of
# index k mod 16, all writing one folder on a shared ReadWriteMany volume (the split lists from
# `lasermix split uniform`); the merge Job joins the shards' lines into mix.jsonl afterwards.
#   kubectl apply -f docs/k8s/mix-indexed-job.yaml
#   kubectl wait --for=condition=complete job/lasermix-mix --timeout=24h
#   kubectl create -f docs/k8s/mix-merge-job.yaml
# Replace the image, the claim name and the paths with yours; keep `--jobs` equal to the pod's CPUs
# (tests/k8s_manifests.rs runs these commands as the pods would). A failed pod is retried by the Job
# (backoffLimitPerIndex); `--overwrite` removes only the retried shard's own earlier files, and the
# shard redoes its pairs.
apiVersion: batch/v1
kind: Job
metadata:
  name: lasermix-mix
spec:
  completionMode: Indexed
  completions: 16
  parallelism: 16
  backoffLimitPerIndex: 2
  template:
    spec:
      restartPolicy: Never
      containers:
        - name: mix
          image: registry.example.com/lasermix:0.1.0
          command: ["lasermix", "mix", "/data/semantickitti", "--labeled", "/data/splits/semantickitti_10pct.txt", "--unlabeled", "/data/splits/semantickitti_10pct_unlabeled.txt", "--out", "/data/mixed", "--shard", "auto", "--overwrite", "--jobs", "2"]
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
