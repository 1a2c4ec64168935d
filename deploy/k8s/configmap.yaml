# geoloc-server's YAML for every replica (mounted at /etc/geoloc/server.yaml). Only the keys that
# differ from the defaults (deploy/server.example.yaml lists them all); tests/deploy checks that
# geoloc-server --dump-config loads it. deploy/compose.yaml carries the same text.
apiVersion: v1
kind: ConfigMap
metadata:
  name: geoloc-server-config
  labels:
    app.kubernetes.io/name: geoloc-server
    app.kubernetes.io/part-of: geoloc
data:
  server.yaml: |
    # The live store: the map plus the sessions/keyframes log, shared by the replicas.
    map: /var/lib/geoloc/store/map.sqlite
    # Replicas on several nodes: put the results log (sessions, keyframes, poses, objects) in
    # PostgreSQL instead, and give every pod its own read-only copy of the map (an image layer or
    # a ReadOnlyMany volume; no seeding, no podAffinity). The password comes from the
    # environment (PGPASSWORD from a Secret), never from this file. Then:
    # results_store: postgresql://geoloc@geoloc-postgres:5432/geoloc?sslmode=require
    listen: "0.0.0.0:50051"
    worker_threads: 2
    max_sessions: 64
    max_message_mib: 16
    # terminationGracePeriodSeconds (30) leaves room for this drain plus the checkpoint.
    shutdown_deadline_s: 10
    tls:
      # Plaintext inside the cluster only: TLS ends at the ingress / nginx in front.
      allow_insecure: true
    admission:
      # Every stream arrives from the proxy's address; per-client limits live in nginx.
      max_streams_per_peer: 0
    log:
      json: true
