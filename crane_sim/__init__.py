"""crane_sim: simulator of the load carried by a mobile (truck) crane."""
