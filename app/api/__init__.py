"""The HTTP API: FastAPI routers, request/response schemas and the error mapping (thin)."""
