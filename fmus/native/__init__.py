"""The native kind of the FMUs: the same models as C99 FMUs that need nothing from their host.

``src/`` holds the FMI framework written once (model.h is its contract with a model file),
``models/`` one C file per model, ``registry`` names each model's sources, ``interface``
generates the C variable table from the same port tables as the python kind, ``build`` compiles
(``python -m ziglang cc`` or a given compiler) and packs the FMU. docs/architecture.md.
"""
