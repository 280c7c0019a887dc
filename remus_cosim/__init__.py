"""remus-cosim: the REMUS AUV, the paper's RBF-SMC law and friends as FMI 2.0 co-simulation FMUs.

One import namespace over the project's top-level folders (pyproject.toml maps them):

- ``remus_cosim.plant``       REMUS physics, plain numpy            (``plant/``)
- ``remus_cosim.controller``  control laws, plain numpy             (``controller/``)
- ``remus_cosim.fmus``        pythonfmu slaves, port tables, builder (``fmus/``)
- ``remus_cosim.scenarios``   scenario files and their language      (``scenarios/``)
- ``remus_cosim.runner``      fmpy master, run, campaigns, CLI, bench (``runner/``)
- ``remus_cosim.analysis``    metrics, plots, reports                (``analysis/``)
"""

__version__ = "0.1.0"
