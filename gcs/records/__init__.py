"""What the GCS keeps: the state DB, the telemetry logs, and the tools that read them back.

- :mod:`~gcs.records.store`: the state DB (sqlite, WAL): vessels, paths, survey progress,
  restored at start-up; the records it persists are :mod:`gcs.core.records`, its schema and row
  checks :mod:`~gcs.records.store_schema`.
- :mod:`~gcs.records.tlog`: the radio's frames as MAVProxy-compatible tlogs, rotated by size
  or time, with an index; :mod:`~gcs.records.standard_tlog` the stock boats' messages.
- :mod:`~gcs.records.replay`: ``oceano replay``, a tlog back through a core.
- :mod:`~gcs.records.logtools`, :mod:`~gcs.records.dialect_install`: ``oceano logdump`` and
  pymavlink's tools on our dialect.
- :mod:`~gcs.records.lograte`: log lines for a repeated condition, rate-limited with a count.

The modules are imported where they are used (this face loads none of them: sqlite and the
tools stay out of a process that does not need them).
"""
