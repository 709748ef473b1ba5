# The merge after docs/k8s/eval-indexed-job.yaml has completed: one pod joining the 16 shards'
# confusion matrices of /data/eval into eval.json, every metric computed from the sum, byte for byte
# one unsharded `eval --out`'s (it names any shard that is missing).
apiVersion: batch/v1
kind: Job
metadata:
  name: lasermix-eval-merge
spec:
  backoffLimit: 0
  template:
    spec:
      restartPolicy: Never
      containers:
        - name: merge
          image: registry.example.com/lasermix:0.1.0
          command: ["lasermix", "merge", "/data/eval"]
          volumeMounts:
            - name: data
              mountPath: /data
      volumes:
        - name: data
          persistentVolumeClaim:
            claimName: lidar-data
