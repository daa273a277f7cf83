# One image for every service of the stack (the command picks the service).
FROM python:3.11-slim
WORKDIR /app
COPY pyproject.toml README.md ./
COPY ftc_bus ftc_bus
COPY ftc_aircraft ftc_aircraft
COPY plant_service plant_service
COPY fcc_service fcc_service
COPY detector_service detector_service
COPY ground_station ground_station
COPY ftc_stack ftc_stack
RUN pip install --no-cache-dir . && ftc --help >/dev/null
ENV FTC_CACHE_DIR=/tmp/ftc-cache
