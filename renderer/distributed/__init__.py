"""Rendering past one process: Dask distributed workers, each keeping one Renderer across its chunks.

``cluster.py`` opens the client (a local cluster, a scheduler address or a dask-jobqueue config),
``pool.py`` cuts the frames into contiguous chunks and gathers their results on the client,
``tasks.py`` is what runs on a worker, ``devices.py`` picks each worker's EGL device. Nothing here
imports Dask at module level: a plain ``luces render`` never loads it (docs/distributed.md).
"""
