"""Models for control design: PD/PID tuning, the MODEL.json contents, python-control objects.

``tuning`` (pole placement on 1 / (J s^2 + B s)), ``export`` (what MODEL.json holds and its
checks), ``model`` (the python-control objects built from it: the only module that imports
python-control). Reading the file is :mod:`inertia_study.io.model_json`.
"""
