"""The ground floor every room may use: TOML data files by name or path, outputs written
by rename, option checks and bounds, run folders and their locks, run-size limits,
measured data files, warnings as lines, and matplotlib figures (imported lazily)."""
