"""Training and assessment of capsule operators: drills, scores, learning curves, records.

- :mod:`sim.training.drills`: the drills (``compass``, ``numbers``, ``landmarks``), each a pure
  function of the capsule's pose over time (:meth:`Drill.update`), seeded.
- :mod:`sim.training.markers`: the numbers drill's markers on the mucosa and when one is seen.
- :mod:`sim.training.scores`: the scores of one attempt, from the simulation's samples.
- :mod:`sim.training.cusum`: the learning-curve CUSUM of a trainee's passes and failures.
- :mod:`sim.training.records`: the trainee records (SQLite, the standard library's ``sqlite3``).

No sockets, no threads: the backend (``server/drill_runner.py``), the experiments and the
``python -m app.training`` tools run the same code.
"""
