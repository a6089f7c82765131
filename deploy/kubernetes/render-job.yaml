# One render split over a Kubernetes Indexed Job, then merged by a second Job.
#
#   kubectl apply -f render-job.yaml          # volume claim, parts Job and merge Job
#   kubectl wait --for=condition=complete job/bdpm-merge --timeout=24h
#   kubectl logs job/bdpm-merge                # the merge Job waits for the parts itself
#
# Each pod renders part JOB_COMPLETION_INDEX+1 of BDPM_PART_COUNT (`bdpm render --part auto`)
# and writes its exact sums to the shared volume; the merge Job adds them into merged.exr.
# Keep BDPM_PART_COUNT equal to `completions`. The image must contain the `bdpm` binary
# (`cargo install --path std-host`; the README shows a two-stage Dockerfile).
apiVersion: v1
kind: PersistentVolumeClaim
metadata:
  name: bdpm-parts
  labels: {app.kubernetes.io/name: bdpm, app.kubernetes.io/component: storage}
spec:
  accessModes: [ReadWriteMany]     # every pod of the Job writes its own part file
  resources:
    requests:
      storage: 10Gi
---
apiVersion: batch/v1
kind: Job
metadata:
  name: bdpm-parts
  labels: {app.kubernetes.io/name: bdpm, app.kubernetes.io/component: parts}
spec:
  completionMode: Indexed
  completions: 8                   # = BDPM_PART_COUNT
  parallelism: 8
  backoffLimitPerIndex: 2          # a failed part is retried on its own (Kubernetes >= 1.29)
  template:
    metadata:
      labels: {app.kubernetes.io/name: bdpm, app.kubernetes.io/component: parts}
    spec:
      restartPolicy: Never
      terminationGracePeriodSeconds: 300   # SIGTERM: bdpm ends the iteration in flight, keeps the sums
      containers:
        - name: render
          image: bdpm:latest
          env:
            - {name: BDPM_PART_COUNT, value: "8"}
            - {name: SCENE, value: svcm-point}
            - {name: ITERATIONS, value: "256"}
            - {name: RENDER_ARGS, value: "--strategy optimal-box --seed 1"}
          command: [sh, -c]
          # A retried pod continues its part from the sums it kept (--resume) instead of
          # starting again; a complete part is left as it is.
          args:
            - |
              set -e
              part=/parts/part-$JOB_COMPLETION_INDEX
              if [ -f "$part.accum" ]; then
                exec bdpm render --resume "$part.accum" --quiet
              fi
              exec bdpm render --scene "$SCENE" --iterations "$ITERATIONS" --part auto \
                --out "$part.exr" --quiet $RENDER_ARGS
          resources:
            requests: {cpu: "4", memory: 2Gi}
            limits: {memory: 4Gi}
          volumeMounts:
            - {name: parts, mountPath: /parts}
      volumes:
        - name: parts
          persistentVolumeClaim: {claimName: bdpm-parts}
---
apiVersion: batch/v1
kind: Job
metadata:
  name: bdpm-merge
  labels: {app.kubernetes.io/name: bdpm, app.kubernetes.io/component: merge}
spec:
  backoffLimit: 0                  # a refused merge names the bad part: fix it, do not retry
  template:
    metadata:
      labels: {app.kubernetes.io/name: bdpm, app.kubernetes.io/component: merge}
    spec:
      restartPolicy: Never
      initContainers:
        # Waits until every part has written its sums (the parts Job may still be running
        # when this Job is created with the rest of the file).
        - name: wait-for-parts
          image: bdpm:latest
          env:
            - {name: BDPM_PART_COUNT, value: "8"}
          command: [sh, -c]
          args:
            - |
              i=0
              while [ "$i" -lt "$BDPM_PART_COUNT" ]; do
                while ! grep -q '"interrupted": false' "/parts/part-$i.json" 2>/dev/null; do sleep 10; done
                i=$((i + 1))
              done
          volumeMounts:
            - {name: parts, mountPath: /parts}
      containers:
        - name: merge
          image: bdpm:latest
          command: [sh, -c]
          args:
            - exec bdpm merge /parts/part-*.accum --out /parts/merged.exr
          volumeMounts:
            - {name: parts, mountPath: /parts}
      volumes:
        - name: parts
          persistentVolumeClaim: {claimName: bdpm-parts}
