"""Errors of the GCS service; the root is :class:`GcsError`."""


class GcsError(Exception):
    """Root of every error the GCS raises on purpose."""


class TlogOpenError(GcsError, OSError):
    """The tlog cannot be opened for appending (a directory, no permission, no such device); names the path.

    Raised at start-up only: once the service runs, a failing tlog is counted and retried, never raised.
    """


class StoreError(GcsError, RuntimeError):
    """The state database cannot be opened, is not ours, or holds a row that is not valid; names the file,
    and the table and row when one is at fault."""
