"""Simulated plant, evader, baselines, scenarios and emulators (software in the loop)."""
