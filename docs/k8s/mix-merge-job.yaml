# The merge after docs/k8s/mix-indexed-job.yaml has completed: one pod joining the 16 shards' lines
# of /data/mixed into mix.jsonl, byte for byte one unsharded run's (it names any shard that is
# missing).
apiVersion: batch/v1
kind: Job
metadata:
  name: lasermix-mix-merge
spec:
  backoffLimit: 0
  template:
    spec:
      restartPolicy: Never
      containers:
        - name: merge
          image: registry.example.com/lasermix:0.1.0
          command: ["lasermix", "merge", "/data/mixed"]
          volumeMounts:
            - name: data
              mountPath: /data
      volumes:
        - name: data
          persistentVolumeClaim:
            claimName: lidar-data
