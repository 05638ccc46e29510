"""Adapters to third-party MARL frameworks (each imports its framework; none is imported by
``uuv_marl`` itself)."""
