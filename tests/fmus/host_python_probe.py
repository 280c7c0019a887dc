"""Run every given FMU in THIS interpreter through fmpy; print what happened as JSON.

Used by test_fmu_host_pythons.py as ``<python> host_python_probe.py LOGGING FMU...``
in venvs of other CPython versions, where remus-cosim is not installed: it needs
only fmpy (and numpy, unless the test hides it with ``--hide-numpy``). Real
input i (in the modelDescription's order) is held at 0.01 (i + 1); every FMU
steps 20 times by 0.05 s with its default parameters; the Real outputs after the
last step are printed, or the failure and every message the FMU logged.
"""

import ctypes
import json
import sys


def main(argv):
    logging_on = argv[0] == "1"
    hide_numpy = "--hide-numpy" in argv
    paths = [a for a in argv[1:] if a != "--hide-numpy"]
    from fmpy import extract, read_model_description
    from fmpy.fmi1 import calloc, free
    from fmpy.fmi2 import (
        FMU2Slave,
        fmi2CallbackAllocateMemoryTYPE,
        fmi2CallbackFreeMemoryTYPE,
        fmi2CallbackFunctions,
        fmi2CallbackLoggerTYPE,
    )
    from fmpy.logging import addLoggerProxy

    out = {"python": sys.version.split()[0], "fmus": {}}
    messages = []

    def log(env, instance, status, category, message):
        messages.append([int(status), (message or b"").decode("utf-8", "replace")])

    cb = fmi2CallbackFunctions()
    cb.logger = fmi2CallbackLoggerTYPE(log)
    cb.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
    cb.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
    addLoggerProxy(ctypes.byref(cb))
    for path in paths:
        md = read_model_description(path)
        name = md.modelName
        del messages[:]
        s = FMU2Slave(guid=md.guid, unzipDirectory=extract(path), instanceName=name,
                      modelIdentifier=md.coSimulation.modelIdentifier)
        if hide_numpy:  # fmpy has done its imports; the FMU's import of numpy now fails
            for m in [m for m in sys.modules if m == "numpy" or m.startswith("numpy.")]:
                sys.modules[m] = None
        try:
            s.instantiate(callbacks=cb, loggingOn=logging_on)
        except Exception as exc:
            out["fmus"][name] = {"instantiated": False, "error": str(exc),
                                 "log": list(messages)}
            continue
        inputs = [v.valueReference for v in md.modelVariables
                  if v.causality == "input" and v.type == "Real"]
        outputs = [(v.name, v.valueReference) for v in md.modelVariables
                   if v.causality == "output" and v.type == "Real"]
        s.setupExperiment(startTime=0.0)
        s.enterInitializationMode()
        s.exitInitializationMode()
        for k in range(20):
            s.setReal(inputs, [0.01 * (i + 1) for i in range(len(inputs))])
            s.doStep(currentCommunicationPoint=k * 0.05, communicationStepSize=0.05)
        values = s.getReal([vr for _, vr in outputs])
        s.terminate()
        s.fmi2FreeInstance(s.component)  # no dlclose (see runner/master.py FmuSlave.free)
        got = {n: repr(x) for (n, _), x in zip(outputs, values, strict=True)}
        out["fmus"][name] = {"instantiated": True, "log": list(messages), "outputs": got}
    sys.stdout.write(json.dumps(out) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
