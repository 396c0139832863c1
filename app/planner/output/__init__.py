"""What the planner hands back: the plan assembled from a solution, and its GeoJSON."""
