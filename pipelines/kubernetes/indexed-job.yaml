# A Kubernetes Indexed Job: one pod per shard. Kubernetes sets JOB_COMPLETION_INDEX in each
# pod; --shards gives the count (keep it equal to `completions`). The manifest, the inputs
# and the outputs live on a shared volume; merge afterwards with
#   iblbake batch /assets/pipeline.toml --merge /assets/summaries
apiVersion: batch/v1
kind: Job
metadata:
  name: iblbake
spec:
  completionMode: Indexed
  completions: 8
  parallelism: 8
  backoffLimit: 0
  template:
    spec:
      restartPolicy: Never
      containers:
        - name: bake
          image: registry.example.com/iblbake:0.1.0
          command:
            - iblbake
            - batch
            - /assets/pipeline.toml
            - --shard
            - auto
            - --shards
            - "8"
            - --summary-dir
            - /assets/summaries
          resources:
            requests:
              cpu: "2"
              memory: 2Gi
          volumeMounts:
            - name: assets
              mountPath: /assets
      volumes:
        - name: assets
          persistentVolumeClaim:
            claimName: environments
