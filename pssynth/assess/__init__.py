"""Assessment: scenarios, sweeps, indices, baselines, report.

The sweep API is exported lazily (it imports pandas)::

    from pssynth.assess import evaluate, standard_sweep
    res = evaluate(case, [design], standard_sweep(case))
"""

_LAZY = {"evaluate": "pssynth.assess.sweep", "SweepResult": "pssynth.assess.sweep",
         "Scenario": "pssynth.assess.scenarios", "Disturbance": "pssynth.assess.scenarios",
         "standard_sweep": "pssynth.assess.scenarios",
         "base_scenario": "pssynth.assess.scenarios",
         "write_report": "pssynth.assess.report"}

__all__ = sorted(_LAZY)


def __getattr__(name):
    if name in _LAZY:
        import importlib

        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'pssynth.assess' has no attribute {name!r}")
