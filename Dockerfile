# Rowpilot with its embedded simulator. Build: docker build -t rowpilot .
# Run:   docker run --rm -p 8000:8000 -v rowpilot:/data rowpilot
#        (the server on the example field; the operator token is printed and kept in /data)
FROM node:20-slim AS console
WORKDIR /build
COPY package.json package-lock.json vite.config.ts ./
COPY frontend ./frontend
RUN npm ci --no-audit --no-fund && npm run build

FROM python:3.11-slim
ENV PYTHONDONTWRITEBYTECODE=1 PIP_NO_CACHE_DIR=1
WORKDIR /app
COPY pyproject.toml README.md ./
COPY backend ./backend
RUN pip install .
COPY fields ./fields
COPY surveys ./surveys
COPY --from=console /build/frontend/dist ./frontend/dist
EXPOSE 8000
ENTRYPOINT ["rowpilot"]
CMD ["serve", "--host", "0.0.0.0", "--port", "8000", "--field", "wageningen-2008", \
     "--db", "/data/rowpilot.sqlite", "--console", "/app/frontend/dist"]
