"""The server: FastAPI routers over the live control loop, the run store and the surveys."""
