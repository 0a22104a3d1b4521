"""What an operator sees and says: the terminal console, the web console, the files they name.

- :mod:`~gcs.operator.console`: ``oceano console``, the fleet table from the bus.
- :mod:`~gcs.operator.web`: ``oceano web``, the browser console (its server, bridge and pages).
- :mod:`~gcs.operator.files`: which files an operator's command may read (missions, regions).

The modules are imported where they are used (this face loads none of them).
"""
