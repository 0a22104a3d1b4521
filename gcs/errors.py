"""Errors of the GCS service; the root is :class:`GcsError`."""


class GcsError(Exception):
    """Root of every error the GCS raises on purpose."""
