"""Benchmarks behind `sonify bench`: each reports ratios against a baseline measured in the same run
(never a bare wall time), as plain text or JSON."""
