"""Plans found fast without proof: the randomised greedy construction."""
