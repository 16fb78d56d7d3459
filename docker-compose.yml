# The whole objnav system in containers: `docker compose up`.
# Environment names are the services' settings (see README "Configuration"); a test checks them.
# Ports are published on 127.0.0.1 only; services bind 0.0.0.0 inside their containers, so they
# need the shared token: OBJNAV_API_TOKEN=... OBJNAV_REDIS_PASSWORD=... docker compose up
x-service: &service
  build: .
  image: objnav:latest
  restart: unless-stopped
  depends_on:
    redis:
      condition: service_healthy

services:
  redis:
    image: redis:7
    # the password reaches redis-server on stdin (`redis-server -`) and redis-cli in REDISCLI_AUTH,
    # never on a command line: the host's `ps` shows the containers' processes to every user; the
    # image's entrypoint still drops to its redis user (stdin passes through its exec)
    command: ["sh", "-c", "printf 'requirepass %s\\n' \"$$OBJNAV_REDIS_PASSWORD\" | exec docker-entrypoint.sh redis-server - --appendonly yes"]
    environment:
      OBJNAV_REDIS_PASSWORD: ${OBJNAV_REDIS_PASSWORD:?set OBJNAV_REDIS_PASSWORD}
    volumes: ["redis-data:/data"]
    ports: ["127.0.0.1:6390:6379"]
    healthcheck:
      test: ["CMD-SHELL", "REDISCLI_AUTH=\"$$OBJNAV_REDIS_PASSWORD\" redis-cli ping"]
      interval: 5s
      timeout: 3s
      retries: 20

  sim:
    <<: *service
    command: ["objnav", "serve", "sim"]
    ports: ["127.0.0.1:8101:8101"]
    environment:
      OBJNAV_SIM_HOST: 0.0.0.0
      OBJNAV_API_TOKEN: ${OBJNAV_API_TOKEN:?set OBJNAV_API_TOKEN (16+ characters)}
      OBJNAV_SIM_PORT: "8101"
      OBJNAV_SIM_REDIS_URL: redis://:${OBJNAV_REDIS_PASSWORD:?set OBJNAV_REDIS_PASSWORD}@redis:6379/0
    healthcheck:
      test: ["CMD", "curl", "-fsS", "http://127.0.0.1:8101/readyz"]
      interval: 10s
      timeout: 5s
      retries: 30

  mapper:
    <<: *service
    command: ["objnav", "serve", "mapper"]
    ports: ["127.0.0.1:8102:8102"]
    environment:
      OBJNAV_MAPPER_HOST: 0.0.0.0
      OBJNAV_API_TOKEN: ${OBJNAV_API_TOKEN:?set OBJNAV_API_TOKEN (16+ characters)}
      OBJNAV_MAPPER_PORT: "8102"
      OBJNAV_MAPPER_REDIS_URL: redis://:${OBJNAV_REDIS_PASSWORD:?set OBJNAV_REDIS_PASSWORD}@redis:6379/0
    healthcheck:
      test: ["CMD", "curl", "-fsS", "http://127.0.0.1:8102/readyz"]
      interval: 10s
      timeout: 5s
      retries: 30

  detector:
    <<: *service
    command: ["objnav", "serve", "detector"]
    ports: ["127.0.0.1:8103:8103"]
    environment:
      OBJNAV_DETECTOR_HOST: 0.0.0.0
      OBJNAV_API_TOKEN: ${OBJNAV_API_TOKEN:?set OBJNAV_API_TOKEN (16+ characters)}
      OBJNAV_DETECTOR_PORT: "8103"
      OBJNAV_DETECTOR_REDIS_URL: redis://:${OBJNAV_REDIS_PASSWORD:?set OBJNAV_REDIS_PASSWORD}@redis:6379/0
    healthcheck:
      test: ["CMD", "curl", "-fsS", "http://127.0.0.1:8103/readyz"]
      interval: 10s
      timeout: 5s
      retries: 30

  scorer:
    <<: *service
    command: ["objnav", "serve", "scorer"]
    ports: ["127.0.0.1:8104:8104"]
    environment:
      OBJNAV_SCORER_HOST: 0.0.0.0
      OBJNAV_API_TOKEN: ${OBJNAV_API_TOKEN:?set OBJNAV_API_TOKEN (16+ characters)}
      OBJNAV_SCORER_PORT: "8104"
      OBJNAV_SCORER_REDIS_URL: redis://:${OBJNAV_REDIS_PASSWORD:?set OBJNAV_REDIS_PASSWORD}@redis:6379/0
      OBJNAV_SCORER_DETECTOR_URL: http://detector:8103
    healthcheck:
      test: ["CMD", "curl", "-fsS", "http://127.0.0.1:8104/readyz"]
      interval: 10s
      timeout: 5s
      retries: 60

  planner:
    <<: *service
    command: ["objnav", "serve", "planner"]
    ports: ["127.0.0.1:8105:8105"]
    environment:
      OBJNAV_PLANNER_HOST: 0.0.0.0
      OBJNAV_API_TOKEN: ${OBJNAV_API_TOKEN:?set OBJNAV_API_TOKEN (16+ characters)}
      OBJNAV_PLANNER_PORT: "8105"
      OBJNAV_PLANNER_REDIS_URL: redis://:${OBJNAV_REDIS_PASSWORD:?set OBJNAV_REDIS_PASSWORD}@redis:6379/0
    healthcheck:
      test: ["CMD", "curl", "-fsS", "http://127.0.0.1:8105/readyz"]
      interval: 10s
      timeout: 5s
      retries: 30

  orchestrator:
    <<: *service
    command: ["objnav", "serve", "orchestrator"]
    ports: ["127.0.0.1:8100:8100"]
    environment: &orchestrator-env
      OBJNAV_ORCHESTRATOR_HOST: 0.0.0.0
      OBJNAV_API_TOKEN: ${OBJNAV_API_TOKEN:?set OBJNAV_API_TOKEN (16+ characters)}
      OBJNAV_ORCHESTRATOR_PORT: "8100"
      OBJNAV_ORCHESTRATOR_REDIS_URL: redis://:${OBJNAV_REDIS_PASSWORD:?set OBJNAV_REDIS_PASSWORD}@redis:6379/0
      OBJNAV_ORCHESTRATOR_SIM_URL: http://sim:8101
      OBJNAV_ORCHESTRATOR_MAPPER_URL: http://mapper:8102
      OBJNAV_ORCHESTRATOR_DETECTOR_URL: http://detector:8103
      OBJNAV_ORCHESTRATOR_SCORER_URL: http://scorer:8104
      OBJNAV_ORCHESTRATOR_PLANNER_URL: http://planner:8105
    depends_on:
      redis: {condition: service_healthy}
      sim: {condition: service_healthy}
      mapper: {condition: service_healthy}
      detector: {condition: service_healthy}
      scorer: {condition: service_healthy}
      planner: {condition: service_healthy}
    healthcheck:
      test: ["CMD", "curl", "-fsS", "http://127.0.0.1:8100/readyz"]
      interval: 10s
      timeout: 5s
      retries: 30

  # Evaluation workers: `docker compose up --scale worker=4`, then `objnav eval ... --workers 0`
  # (or POST /v1/runs) queues a run in Redis and every worker takes its episodes.
  worker:
    <<: *service
    command: ["objnav", "worker", "--forever"]
    environment: *orchestrator-env
    depends_on:
      orchestrator: {condition: service_healthy}

volumes:
  redis-data:
