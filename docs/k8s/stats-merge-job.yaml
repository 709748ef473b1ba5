# The merge after docs/k8s/stats-indexed-job.yaml has completed: one pod joining the 16 shards'
# counts of /data/stats into stats.json, heatmaps.npy, classes.csv, stats.md and the pictures, byte
# for byte one unsharded run's (it names any shard that is missing).
apiVersion: batch/v1
kind: Job
metadata:
  name: lasermix-stats-merge
spec:
  backoffLimit: 0
  template:
    spec:
      restartPolicy: Never
      containers:
        - name: merge
          image: registry.example.com/lasermix:0.1.0
          command: ["lasermix", "merge", "/data/stats"]
          volumeMounts:
            - name: data
              mountPath: /data
      volumes:
        - name: data
          persistentVolumeClaim:
            claimName: lidar-data
