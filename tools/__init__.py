"""Host-side tools: deployment, simulation, benchmarks (run as python -m tools.NAME)."""
