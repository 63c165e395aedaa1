"""The run catalog (issue 20): every ``hilgw run`` and ``simulate`` registered in SQLite
or PostgreSQL, queried by ``hilgw runs``. See :mod:`hilgw.catalog.store`."""
