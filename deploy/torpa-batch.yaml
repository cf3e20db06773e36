# Nightly torpa batch over the German network as a Kubernetes CronJob that starts an Indexed
# Job: each of the 16 pods optimises shard JOB_COMPLETION_INDEX of 16 (tracks dealt by
# estimated cost, longest first, to the least loaded shard) and writes hive-partitioned
# Parquet to the shared volume. Tracks whose inputs are unchanged since the last night are
# skipped (input fingerprint in runs/).
# Exit codes (README): 3 = some tracks failed for reasons of their data (recorded in errors/):
# that index fails without a retry; any other failure (a crash, an evicted pod) is retried on
# its own index. A night that hangs is ended by activeDeadlineSeconds, so that
# concurrencyPolicy: Forbid never blocks the nights after it.
# Validated in the test suite against Kubernetes' published schemas (kubernetes-validate).
apiVersion: batch/v1
kind: CronJob
metadata:
  name: torpa-batch
spec:
  schedule: "0 1 * * *"
  timeZone: Europe/Berlin
  concurrencyPolicy: Forbid
  startingDeadlineSeconds: 3600
  successfulJobsHistoryLimit: 3
  failedJobsHistoryLimit: 3
  jobTemplate:
    spec:
      completionMode: Indexed
      completions: 16
      parallelism: 16
      backoffLimitPerIndex: 2
      activeDeadlineSeconds: 18000
      podFailurePolicy:
        rules:
          - action: FailIndex
            onExitCodes:
              containerName: torpa
              operator: In
              values: [3]
          - action: Ignore
            onPodConditions:
              - type: DisruptionTarget
                status: "True"
      template:
        spec:
          restartPolicy: Never
          securityContext:
            runAsNonRoot: true
            runAsUser: 10001
          containers:
            - name: torpa
              image: torpa:latest
              args:
                - --log-format
                - json
                - batch
                - --tracks
                - /data/tracks/germany
                - --out
                - /data/results
                - --shards
                - "16"
              env:
                - name: TORPA_LOG
                  value: info
                # rayon's threads match the CPU limit, not the node's cores.
                - name: RAYON_NUM_THREADS
                  value: "2"
              resources:
                requests:
                  cpu: "2"
                  memory: 2Gi
                limits:
                  cpu: "2"
                  memory: 4Gi
              volumeMounts:
                - name: data
                  mountPath: /data
          volumes:
            - name: data
              persistentVolumeClaim:
                claimName: torpa-data
---
# Shared storage for the download cache, the tracks and the results, mounted by every pod.
apiVersion: v1
kind: PersistentVolumeClaim
metadata:
  name: torpa-data
spec:
  accessModes: [ReadWriteMany]
  resources:
    requests:
      storage: 200Gi
