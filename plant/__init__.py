"""REMUS AUV physics in plain numpy: parameters, 6-DOF and reduced models, current, integrators.

Never imports pythonfmu or fmpy (tests/test_layering.py checks it).
"""
