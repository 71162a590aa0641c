"""Gait science as plain library classes (gaitmap style): constructors store parameters,
``detect``/``estimate``/``compute`` set results with trailing underscores.

Each module is one idea; the processors in ``processors/gait_*.py`` wrap them.
"""
