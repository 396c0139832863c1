"""Celery workers: the Celery app and thin tasks (load by id -> planner -> persist)."""
