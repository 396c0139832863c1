"""The dashboard's built files (``dist/``), made from ``frontend/`` by ``scripts/build_dashboard.sh``
and shipped inside the package so that ``sarplan serve`` needs no JavaScript toolchain."""

from pathlib import Path

DIST = Path(__file__).resolve().parent / "dist"
