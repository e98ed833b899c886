"""Committed reel scripts (TOML data, see docs/REELS.md); a package so they ship in wheels."""
