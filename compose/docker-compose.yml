# The stack on a Zenoh router, one container per service, one image for all.
#   compose/make-certs.sh compose/certs && ftc keygen compose/certs/signing.key
#   docker compose -f compose/docker-compose.yml up --build
# FTC_SCENARIO picks the flight (a path inside the image, or mount your own under /runs).
# Across machines: run the router where the others can reach it on port 7447, and point each
# client config's endpoint (zenoh/<service>.json5) at that host; certificates as above.
name: ftc-stack

x-service: &service
  image: ftc-stack:latest
  environment:
    FTC_SIGNING_KEY_FILE: /etc/ftc/certs/signing.key
  volumes:
    - ./zenoh:/etc/ftc/zenoh:ro
    - ./certs:/etc/ftc/certs:ro
    - ./runs:/runs
  restart: "no"

services:
  router:
    <<: *service
    build: { context: .., dockerfile: compose/Dockerfile }
    command: ["ftc", "router", "--config", "/etc/ftc/zenoh/router.json5"]
    ports: ["7447:7447"]
    restart: unless-stopped
    healthcheck:
      test: ["CMD", "ftc", "health", "--service", "router", "--bus-config", "/etc/ftc/zenoh/ground_station.json5"]
      interval: 5s
      timeout: 5s
      retries: 5

  trim:
    <<: *service
    command: ["ftc", "trim", "--scenario", "${FTC_SCENARIO:-/app/ftc_stack/scenarios/case1_linear.toml}",
              "-o", "/runs/operating_point.json"]

  plant:
    <<: *service
    command: ["ftc", "plant", "--scenario", "${FTC_SCENARIO:-/app/ftc_stack/scenarios/case1_linear.toml}",
              "--bus-config", "/etc/ftc/zenoh/plant.json5"]
    depends_on:
      router: { condition: service_healthy }
    healthcheck:
      test: ["CMD", "ftc", "health", "--service", "plant", "--bus-config", "/etc/ftc/zenoh/plant.json5"]
      interval: 5s

  fcc:
    <<: *service
    command: ["ftc", "fcc", "--scenario", "${FTC_SCENARIO:-/app/ftc_stack/scenarios/case1_linear.toml}",
              "--bus-config", "/etc/ftc/zenoh/fcc.json5", "--operating-point", "/runs/operating_point.json",
              "--checkpoint", "/runs/fcc_checkpoint.pkl"]
    depends_on:
      router: { condition: service_healthy }
      trim: { condition: service_completed_successfully }
    healthcheck:
      test: ["CMD", "ftc", "health", "--service", "fcc", "--bus-config", "/etc/ftc/zenoh/fcc.json5"]
      interval: 5s

  detector:
    <<: *service
    command: ["ftc", "detector", "--scenario", "${FTC_SCENARIO:-/app/ftc_stack/scenarios/case1_linear.toml}",
              "--bus-config", "/etc/ftc/zenoh/detector.json5", "--operating-point", "/runs/operating_point.json"]
    depends_on:
      router: { condition: service_healthy }
      trim: { condition: service_completed_successfully }
    healthcheck:
      test: ["CMD", "ftc", "health", "--service", "detector", "--bus-config", "/etc/ftc/zenoh/detector.json5"]
      interval: 5s

  ground:
    <<: *service
    command: ["ftc", "ground", "--scenario", "${FTC_SCENARIO:-/app/ftc_stack/scenarios/case1_linear.toml}",
              "--bus-config", "/etc/ftc/zenoh/ground_station.json5", "--out", "/runs"]
    depends_on:
      router: { condition: service_healthy }
    healthcheck:
      test: ["CMD", "ftc", "health", "--service", "ground_station", "--bus-config",
             "/etc/ftc/zenoh/ground_station.json5"]
      interval: 5s
