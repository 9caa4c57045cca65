# One image for every cbrsoccer service: `cbrsoccer sim|robot|referee|...` picks the role.
FROM python:3.11-slim

ENV PYTHONDONTWRITEBYTECODE=1 PYTHONUNBUFFERED=1
WORKDIR /app
COPY pyproject.toml README.md ./
COPY cbr ./cbr
COPY field_sim ./field_sim
COPY agents ./agents
COPY referee ./referee
COPY chaos ./chaos
COPY bus ./bus
COPY launcher ./launcher
RUN pip install --no-cache-dir . && useradd --create-home player && mkdir /data && chown player /data
USER player
ENTRYPOINT ["cbrsoccer"]
CMD ["--help"]
