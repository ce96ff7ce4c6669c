# The prediction service: serving dependencies only (the `serve` extra, no torch), the shipped
# model baked in, a non-root user, a health check on /healthz.

FROM python:3.11-slim AS build
WORKDIR /src
COPY pyproject.toml README.md ./
COPY sfmgnet ./sfmgnet
COPY service ./service
COPY clients ./clients
COPY model_export ./model_export
RUN pip wheel --no-cache-dir --no-deps --wheel-dir /wheels .

FROM python:3.11-slim
ENV PYTHONDONTWRITEBYTECODE=1 PYTHONUNBUFFERED=1
RUN useradd --create-home --uid 10001 sfmgnet
COPY --from=build /wheels /wheels
RUN pip install --no-cache-dir "$(ls /wheels/sfmgnet-*.whl)[serve]" && rm -rf /wheels
WORKDIR /app
COPY models/sfmgnet.onnx models/sfmgnet.json models/sfmgnet-fast.onnx models/sfmgnet-fast.json ./models/
# The compiled buckets of both graphs (generic x86-64): the latency path of one scene.
COPY models/*.vmfb ./models/
USER sfmgnet
# Every setting is an SFMGNET_* variable (docs/service.md); `docker run -e` sets the others.
ENV SFMGNET_HOST=0.0.0.0 SFMGNET_PORT=8000
EXPOSE 8000
HEALTHCHECK --interval=30s --timeout=3s --start-period=20s --retries=3 \
    CMD python -c "import os, sys, urllib.request; sys.exit(urllib.request.urlopen('http://127.0.0.1:' + os.environ['SFMGNET_PORT'] + '/healthz', timeout=2).status != 200)"
CMD ["sfmgnet", "serve"]
