"""Throughput benchmarks; run ``python -m harv_torchrl.bench --help`` (see ``__main__``)."""
