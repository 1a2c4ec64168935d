# geoloc-server replicas. All of them open ONE SQLite store (map + results log, WAL mode), which
# is only safe for processes on one host: the store is a ReadWriteOnce volume and the pods are
# required onto the node that holds it (podAffinity below). Replicas on several nodes put the
# results log in PostgreSQL (results_store in configmap.yaml) and each mount a read-only map copy:
# then drop the seed init container, the RWO store volume and the podAffinity.
apiVersion: apps/v1
kind: Deployment
metadata:
  name: geoloc-server
  labels:
    app.kubernetes.io/name: geoloc-server
    app.kubernetes.io/part-of: geoloc
spec:
  replicas: 2
  selector:
    matchLabels:
      app.kubernetes.io/name: geoloc-server
  strategy:
    type: RollingUpdate
    rollingUpdate:
      maxUnavailable: 0
      maxSurge: 1
  template:
    metadata:
      labels:
        app.kubernetes.io/name: geoloc-server
        app.kubernetes.io/part-of: geoloc
    spec:
      # SIGTERM drains open Fly streams for shutdown_deadline_s (10 s) and then checkpoints the
      # store; the kubelet must not SIGKILL before that.
      terminationGracePeriodSeconds: 30
      securityContext:
        runAsNonRoot: true
        runAsUser: 10001
        runAsGroup: 10001
        fsGroup: 10001
        seccompProfile:
          type: RuntimeDefault
      affinity:
        podAffinity:
          # One SQLite store = one host (WAL needs shared memory between the processes).
          requiredDuringSchedulingIgnoredDuringExecution:
            - labelSelector:
                matchLabels:
                  app.kubernetes.io/name: geoloc-server
              topologyKey: kubernetes.io/hostname
      initContainers:
        # Seeds the live store from the read-only map once: copy, then `ln` (atomic, fails if
        # the store exists), so a second pod starting at the same time never replaces a store
        # a running server has open.
        - name: seed-store
          image: geoloc-server:latest
          command:
            - sh
            - -c
            - >-
              test -f /var/lib/geoloc/store/map.sqlite ||
              { cp /var/lib/geoloc/seed/map.sqlite /var/lib/geoloc/store/.seed.$HOSTNAME &&
              ln /var/lib/geoloc/store/.seed.$HOSTNAME /var/lib/geoloc/store/map.sqlite;
              rm -f /var/lib/geoloc/store/.seed.$HOSTNAME;
              test -f /var/lib/geoloc/store/map.sqlite; }
          securityContext:
            allowPrivilegeEscalation: false
            readOnlyRootFilesystem: true
            capabilities:
              drop: ["ALL"]
          volumeMounts:
            - name: map-seed
              mountPath: /var/lib/geoloc/seed
              readOnly: true
            - name: store
              mountPath: /var/lib/geoloc/store
      containers:
        - name: geoloc-server
          image: geoloc-server:latest
          args: ["--config", "/etc/geoloc/server.yaml"]
          ports:
            - name: grpc
              containerPort: 50051
              protocol: TCP
          # Native gRPC probes against grpc.health.v1 (Kubernetes >= 1.24). The server answers
          # SERVING once the map is open, and NOT_SERVING while it drains.
          readinessProbe:
            grpc:
              port: 50051
            periodSeconds: 5
            failureThreshold: 2
          livenessProbe:
            grpc:
              port: 50051
            initialDelaySeconds: 10
            periodSeconds: 10
            failureThreshold: 3
          resources:
            requests:
              cpu: "1"
              memory: 1Gi
            limits:
              memory: 4Gi
          securityContext:
            allowPrivilegeEscalation: false
            readOnlyRootFilesystem: true
            capabilities:
              drop: ["ALL"]
          volumeMounts:
            - name: config
              mountPath: /etc/geoloc
              readOnly: true
            - name: map-seed
              mountPath: /var/lib/geoloc/seed
              readOnly: true
            # The only writable path: the store (map + results log, with its -wal/-shm).
            - name: store
              mountPath: /var/lib/geoloc/store
            - name: tmp
              mountPath: /tmp
      volumes:
        - name: config
          configMap:
            name: geoloc-server-config
        - name: map-seed
          persistentVolumeClaim:
            claimName: geoloc-map-seed
            readOnly: true
        - name: store
          persistentVolumeClaim:
            claimName: geoloc-store
        - name: tmp
          emptyDir:
            sizeLimit: 256Mi
