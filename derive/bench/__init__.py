"""Benchmark support: accuracy metrics, peer implementations (the machine probe is derive.machine)."""
