"""Fleets of recordings on Dask (``inertia-study batch``): finding inputs, the result cache, the tasks.

* :mod:`.inputs`: files, folders and globs to a list of recordings; content hashes;
* :mod:`.cache`: one result per recording, keyed by its content hash and the options;
* :mod:`.tasks`: what runs on a worker (the robot loaded once per worker process);
* :mod:`.cluster`: a ``LocalCluster`` or an existing scheduler;
* :mod:`.batch`: the run: plan, submit what the cache lacks, collect.

The computation itself is the pure core's (:mod:`inertia_study.analysis.fleet`); Dask is
imported here only, lazily.
"""

SPLIT_SAMPLES = 1 << 21  # ~2.1 M samples, 35 min at 1 kHz: ranges of a longer recording go to several workers
