"""sarplan: mission planning for search-and-rescue robot fleets."""
