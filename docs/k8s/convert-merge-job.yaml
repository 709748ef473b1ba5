# The merge after docs/k8s/convert-indexed-job.yaml has completed: one pod joining the 16 shard
# manifests of /data/cache into manifest.json (it names any shard that is missing).
apiVersion: batch/v1
kind: Job
metadata:
  name: lasermix-convert-merge
spec:
  backoffLimit: 0
  template:
    spec:
      restartPolicy: Never
      containers:
        - name: merge
          image: registry.example.com/lasermix:0.1.0
          command: ["lasermix", "merge", "/data/cache"]
          volumeMounts:
            - name: data
              mountPath: /data
      volumes:
        - name: data
          persistentVolumeClaim:
            claimName: lidar-data
