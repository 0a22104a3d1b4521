"""Oceano's ground control station: links → core → records, proxy, bus, mesh, operator, survey.

The folders follow the data (README, "What is here"); :mod:`gcs.service` composes them into the
``oceano gcs`` process and :mod:`gcs.cli` is the ``oceano`` command line.
"""
