"""Orchestration used by the API and the workers: create, run, cancel and read missions."""
