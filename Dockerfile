# Rowpilot with its embedded simulator. Build: docker build -t rowpilot .
# Run:   docker run --rm rowpilot            (summary of the example field)
FROM python:3.11-slim
ENV PYTHONDONTWRITEBYTECODE=1 PIP_NO_CACHE_DIR=1
WORKDIR /app
COPY pyproject.toml README.md ./
COPY backend ./backend
RUN pip install .
COPY fields ./fields
COPY surveys ./surveys
ENTRYPOINT ["rowpilot"]
CMD ["field", "check", "fields/wageningen-2008"]
