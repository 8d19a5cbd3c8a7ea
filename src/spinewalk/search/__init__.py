"""Design search on Optuna: a study of walker designs, resumable and shared through its storage.

- :mod:`.space`: the search space (``--param alpha=90:175``), checked before any study opens;
- :mod:`.objectives`: objectives, constraints, one design's evaluation and the graded penalty;
- :mod:`.storage`: SQLite / SQLAlchemy / journal storages, heartbeats, retry of dead trials;
- :mod:`.study`: :func:`optimize` (``spinewalk.optimize``), the samplers, the study's record;
- :mod:`.driver`: the ask/tell driver over the executor layer and its :class:`SearchResult`;
- :mod:`.report`: tables and figures of a study, its best design re-simulated.

Named ``search`` and not ``optimize``: ``spinewalk.optimize`` is the function (docs/architecture.md,
"a lazily exported function never shares its module's name").
"""
