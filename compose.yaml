# Two weldforce instances sharing one PostgreSQL database (README: "Running more than one
# instance"). Not a production setup: put a load balancer or reverse proxy in front of the two
# ports, keep the password out of this file (an env file or secrets), and back up the volume
# `pgdata` (or better: pg_dump / your database team's backups).
#
#   docker compose up -d --build
#   docker compose run --rm weldforce-a token create --scope admin
#   curl -H "Authorization: Bearer wf_…" http://127.0.0.1:8081/api/v1/sections
#   curl -H "Authorization: Bearer wf_…" http://127.0.0.1:8082/api/v1/sections

services:
  db:
    image: postgres:15
    environment:
      POSTGRES_USER: weldforce
      POSTGRES_PASSWORD: weldforce
      POSTGRES_DB: weldforce
    volumes:
      - pgdata:/var/lib/postgresql/data
    healthcheck:
      test: ["CMD-SHELL", "pg_isready -U weldforce -d weldforce"]
      interval: 5s
      timeout: 3s
      retries: 20

  weldforce-a:
    build: .
    image: weldforce
    environment:
      WELDFORCE_DATABASE: postgres://weldforce:weldforce@db:5432/weldforce
    ports:
      - "8081:8080"
    depends_on:
      db:
        condition: service_healthy
    restart: unless-stopped

  weldforce-b:
    image: weldforce
    environment:
      WELDFORCE_DATABASE: postgres://weldforce:weldforce@db:5432/weldforce
    ports:
      - "8082:8080"
    depends_on:
      db:
        condition: service_healthy
      weldforce-a:
        condition: service_started
    restart: unless-stopped

volumes:
  pgdata:
