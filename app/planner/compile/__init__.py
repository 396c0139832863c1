"""Compile a scenario into planning data: time base, geometry, grid, energy (eq. 8), the
instance of RP(T, R, kappa), joint paths replayed against it, and valid counting bounds."""
