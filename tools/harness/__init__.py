"""Test and benchmark harness: fault injection, outage proxies, faulty cameras, load generation.

Not part of the installed packages. Tests import it as ``harness`` (pytest's ``pythonpath``); the
scripts in ``tools/`` import it the same way, since Python puts a script's folder on ``sys.path``.
It may import ``agv``, ``edge`` and ``arm``; nothing in them may import it.
"""
