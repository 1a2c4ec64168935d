# Two geoloc-server replicas on one Docker host behind nginx (gRPC, affinity by x-drone-id).
#   docker build -f deploy/Dockerfile -t geoloc-server:latest .
#   GEOLOC_MAP_DIR=/path/to/dir/with/map.sqlite docker compose -f deploy/compose.yaml up -d
#   geoloc-client fly FLIGHT --server 127.0.0.1:8443 --drone-id uav-7
# The replicas share one SQLite store (map + sessions/keyframes log) in the `store` volume: WAL
# lets several processes on ONE host use it. Replicas on several hosts share a PostgreSQL results
# log instead (server key results_store, commented in the server YAML below; tested by
# tests/deploy/nginx_replicas_test.py --results-store postgres), each with its own copy of the
# map. The map you built is mounted read-only and copied into the store once.
# Untested as a whole (no image registry where the tests run): tests/deploy checks its
# invariants, and runs the same nginx config and server YAML with real processes.
name: geoloc

x-geoloc-server: &geoloc-server
  image: geoloc-server:latest
  command: ["--config", "/etc/geoloc/server.yaml"]
  configs:
    - source: geoloc-server-yaml
      target: /etc/geoloc/server.yaml
  user: "10001:10001"
  read_only: true
  tmpfs:
    - /tmp
  cap_drop: [ALL]
  security_opt:
    - no-new-privileges:true
  volumes:
    # The only writable path: the live store (with its -wal and -shm files).
    - store:/var/lib/geoloc/store
  expose:
    - "50051"
  # SIGTERM drains Fly streams for shutdown_deadline_s (10 s), then checkpoints the store.
  stop_signal: SIGTERM
  stop_grace_period: 30s
  restart: unless-stopped
  depends_on:
    seed-store:
      condition: service_completed_successfully

services:
  # One-shot: copies the read-only map into the store unless it is there (`ln` is atomic and
  # fails if the store exists, so a store a server has open is never replaced).
  seed-store:
    image: geoloc-server:latest
    entrypoint: ["sh", "-c"]
    command:
      - >-
        test -f /var/lib/geoloc/store/map.sqlite ||
        { cp /var/lib/geoloc/seed/map.sqlite /var/lib/geoloc/store/.seed.$$HOSTNAME &&
        ln /var/lib/geoloc/store/.seed.$$HOSTNAME /var/lib/geoloc/store/map.sqlite;
        rm -f /var/lib/geoloc/store/.seed.$$HOSTNAME;
        test -f /var/lib/geoloc/store/map.sqlite; }
    user: "10001:10001"
    read_only: true
    cap_drop: [ALL]
    security_opt:
      - no-new-privileges:true
    volumes:
      - ${GEOLOC_MAP_DIR:-./map}:/var/lib/geoloc/seed:ro
      - store:/var/lib/geoloc/store
    restart: "no"

  geoloc-a: *geoloc-server
  geoloc-b: *geoloc-server

  nginx:
    # The version the tests run (Debian 12's nginx 1.22.1); its `listen ... http2` syntax is
    # accepted, with a deprecation warning, by nginx >= 1.25.1.
    image: nginx:1.22.1
    environment:
      GEOLOC_NGINX_LISTEN: "0.0.0.0:8443"
      GEOLOC_REPLICA_A: "geoloc-a:50051"
      GEOLOC_REPLICA_B: "geoloc-b:50051"
    volumes:
      # The image renders /etc/nginx/templates/*.template into conf.d with envsubst.
      - ./nginx-grpc.conf:/etc/nginx/templates/geoloc.conf.template:ro
    ports:
      - "8443:8443"
    depends_on:
      geoloc-a:
        condition: service_healthy
      geoloc-b:
        condition: service_healthy
    restart: unless-stopped

volumes:
  store: {}

configs:
  # The same text as deploy/k8s/configmap.yaml's server.yaml (tests/deploy checks it).
  geoloc-server-yaml:
    content: |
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
