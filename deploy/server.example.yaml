# geoloc-server configuration (geoloc-server --config deploy/server.example.yaml).
# Every key is also a flag; flags given on the command line win over this file.
map: /var/lib/geoloc/map.sqlite
listen: 127.0.0.1:50051
worker_threads: 2            # engine pool; heavy work never runs on gRPC threads
max_queued_tasks: 256        # beyond this, requests get RESOURCE_EXHAUSTED
max_inflight_keyframes: 8    # per session; reads pause beyond this (backpressure)
max_sessions: 64             # concurrent Fly streams
max_message_mib: 16          # largest accepted message
store_images: false          # keep keyframe JPEGs when a client asks (SessionStart.store_images)
reflection: false            # gRPC server reflection (grpcurl); off in production
shutdown_deadline_s: 10      # drain time on SIGTERM before streams are cancelled
