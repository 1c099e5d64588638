"""The edge server as a process: `service.EdgeService` (the loaded model, the configuration and
the request log, one per app), image acquisition from the remote camera over bounded HTTP,
the request log, and the gunicorn settings and error hooks for production.

It may import `edge.vision`, `edge.errors` and `edge.config`; no Flask (gunicorn only in its
hooks, `gunicorn_conf` and `gunicorn_errors`).
"""
