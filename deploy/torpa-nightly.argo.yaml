# The nightly DAG on Kubernetes as an Argo Workflows CronWorkflow: the region's tracks once →
# the optimisation fanned out over 16 shards → the summary. Argo, because Kubernetes' own Jobs
# have no way to say "start after that one succeeded", and Argo is the DAG engine operators
# already run on Kubernetes (the core CronJob in torpa-batch.yaml runs the optimisation alone).
# torpa's exit 3 (some tracks or lines failed for reasons of their data, recorded) is never
# retried and lets the night go on; other failures are retried (crashes, evictions) and stop
# it. Shares the ReadWriteMany claim torpa-data (torpa-batch.yaml) for cache, tracks and
# results. Validated in the test suite against Argo's schema (hera's models of it).
apiVersion: argoproj.io/v1alpha1
kind: CronWorkflow
metadata:
  name: torpa-nightly
spec:
  schedules:
    - "0 1 * * *"
  timezone: Europe/Berlin
  concurrencyPolicy: Forbid
  startingDeadlineSeconds: 3600
  workflowSpec:
    entrypoint: nightly
    activeDeadlineSeconds: 18000
    podGC:
      strategy: OnWorkflowSuccess
    securityContext:
      runAsNonRoot: true
      runAsUser: 10001
    volumes:
      - name: data
        persistentVolumeClaim:
          claimName: torpa-data
    arguments:
      parameters:
        - name: region
          value: germany
        - name: shards
          value: "16"
    templates:
      - name: nightly
        dag:
          tasks:
            - name: tracks
              template: torpa
              arguments:
                parameters:
                  - name: args
                    value: >-
                      tracks --region /etc/torpa/regions/{{workflow.parameters.region}}.toml
                      --cache /data/cache --out /data/tracks/{{workflow.parameters.region}}
            - name: optimise
              depends: tracks
              template: torpa
              withSequence:
                count: "{{workflow.parameters.shards}}"
              arguments:
                parameters:
                  - name: args
                    value: >-
                      batch --tracks /data/tracks/{{workflow.parameters.region}} --out /data/results
                      --shard {{item}}/{{workflow.parameters.shards}}
            - name: network-columns
              depends: optimise
              template: torpa
              withSequence:
                count: "{{workflow.parameters.shards}}"
              arguments:
                parameters:
                  - name: args
                    value: >-
                      network --tracks /data/tracks/{{workflow.parameters.region}} --out /data/results
                      --shard {{item}}/{{workflow.parameters.shards}}
            - name: network
              depends: network-columns
              template: torpa
              arguments:
                parameters:
                  - name: args
                    value: >-
                      network --tracks /data/tracks/{{workflow.parameters.region}} --out /data/results
            - name: summarize
              depends: network
              template: torpa
              arguments:
                parameters:
                  - name: args
                    value: >-
                      summarize --tracks /data/tracks/{{workflow.parameters.region}}
                      --results /data/results --out /data/summary/{{workflow.parameters.region}}
      # One torpa step: its exit 3 counts as done (the data failures are in the tables);
      # any other failure is retried up to twice, except exit 1 (bad invocation or inputs).
      - name: torpa
        inputs:
          parameters:
            - name: args
        retryStrategy:
          limit: "2"
          retryPolicy: Always
          expression: "asInt(lastRetry.exitCode) != 1"
        container:
          image: torpa:latest
          command: [sh, -c]
          args:
            - "torpa --log-format json {{inputs.parameters.args}}; rc=$?; [ $rc = 3 ] && exit 0; exit $rc"
          env:
            - name: TORPA_LOG
              value: info
            - name: RAYON_NUM_THREADS
              value: "2"
          resources:
            requests:
              cpu: "2"
              memory: 4Gi
            limits:
              cpu: "2"
              memory: 16Gi
          volumeMounts:
            - name: data
              mountPath: /data
