"""Models for control design: PD/PID tuning, the MODEL.json contents, python-control objects.

``tuning`` (pole placement on 1 / (J s^2 + B s)), ``export`` (what MODEL.json holds and its
checks), ``model`` (``load_model``: the only module that imports python-control).
"""
