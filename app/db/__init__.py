"""Persistence: SQLModel tables, the engine and the repository (every query lives here)."""
