"""``python -m app.training``: the trainee records' tools, offline (no backend, no console).

- ``export --csv [--db FILE] [--out FILE]``: every attempt as CSV (stdout by default).
- ``report --trainee ID --out DIR [--db FILE]``: an HTML page with the trainee's attempts, the
  CUSUM learning curve of each drill and per-metric trends (PNG plots), readable offline.
"""
