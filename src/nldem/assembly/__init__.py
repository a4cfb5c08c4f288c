"""Assembly: gather per-interaction forces into particles (race-free), and the stress tensor."""
