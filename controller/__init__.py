"""Control in plain numpy: RBF network, the RBF-SMC law, baselines, guidance, allocation.

Never imports pythonfmu or fmpy (tests/test_layering.py checks it).
"""
