"""The catalog's tables (SQLAlchemy Core) and the migrations that build them, in order.

Every table and every column added after the first layout carries ``info={"since": N}``,
the schema version that brought it. Migration N creates the tables of version N and adds
the columns of version N to the tables that existed before, so the layout of any version
is what the definitions below say, filtered by ``since``; a catalog of an older hilgw is
brought up to :data:`SCHEMA_VERSION` on open, step by step, each step in the transaction
that records it in ``schema_version``. Times are UNIX seconds (float), portable between
SQLite and PostgreSQL and cheap to compare; structured parts a query never filters on
(the resolved profile, the per-mode summary) are JSON text.
"""

from __future__ import annotations

from collections.abc import Callable

import sqlalchemy as sa

#: the layout this hilgw writes; older catalogs are migrated up to it on open
SCHEMA_VERSION = 2


def _runs_columns() -> list[sa.Column[object]]:
    """The ``runs`` table's columns, fresh objects on each call (one table per call)."""
    text, real = sa.Text, sa.Float
    return [
        sa.Column("id", sa.String(32), primary_key=True),
        sa.Column("command", sa.String(16), nullable=False),  # run, simulate
        sa.Column("bench_id", sa.String(64), nullable=False, index=True),
        sa.Column("bench_name", text, nullable=False),
        sa.Column("profile_hash", sa.String(64), nullable=False),
        sa.Column("profile_json", text, nullable=False),
        sa.Column("scenario", sa.String(200), nullable=True, index=True),
        sa.Column("parameters_json", text, nullable=False),
        sa.Column("ambient_c", real, nullable=True, index=True),
        sa.Column("controller", sa.String(16), nullable=False),
        sa.Column("transports", text, nullable=False),  # comma-separated endpoint kinds
        sa.Column("host", sa.String(255), nullable=False),
        sa.Column("pid", sa.Integer, nullable=False),
        sa.Column("started_wall_s", real, nullable=False, index=True),
        sa.Column("ended_wall_s", real, nullable=True),
        sa.Column("bench_start_s", real, nullable=False),
        sa.Column("bench_end_s", real, nullable=True),
        sa.Column("state", sa.String(16), nullable=False),  # running, ended
        sa.Column("ended_how", sa.String(16), nullable=True),  # completed ... tripped
        sa.Column("end_detail", text, nullable=False, default=""),
        sa.Column("passed", sa.Boolean, nullable=True, index=True),
        sa.Column("folders_json", text, nullable=False),  # --out, --record, --junit's folder
        sa.Column("summary_json", text, nullable=True),
        sa.Column("timing_json", text, nullable=True),
        # version 2: a heartbeat, so a run killed on another host shows as ended too
        sa.Column("heartbeat_wall_s", real, nullable=True, info={"since": 2}),
    ]


def _verdict_columns() -> list[sa.Column[object]]:
    return [
        sa.Column("run_id", sa.String(32), sa.ForeignKey("runs.id"), primary_key=True),
        sa.Column("seq", sa.Integer, primary_key=True),
        sa.Column("name", sa.Text, nullable=False),
        sa.Column("step", sa.Text, nullable=False),
        sa.Column("passed", sa.Boolean, nullable=False),
        sa.Column("message", sa.Text, nullable=False),
    ]


def _mode_columns() -> list[sa.Column[object]]:
    return [
        sa.Column("run_id", sa.String(32), sa.ForeignKey("runs.id"), primary_key=True),
        sa.Column("seq", sa.Integer, primary_key=True),
        sa.Column("name", sa.Text, nullable=False),
        sa.Column("checked", sa.Boolean, nullable=False),
        sa.Column("passed", sa.Boolean, nullable=False),
        sa.Column("detail_json", sa.Text, nullable=False),  # the summary.json entry
    ]


def _file_columns() -> list[sa.Column[object]]:
    return [
        sa.Column("run_id", sa.String(32), sa.ForeignKey("runs.id"), primary_key=True),
        sa.Column("path", sa.Text, primary_key=True),
        sa.Column("bytes", sa.BigInteger, nullable=False),
    ]


def _comparison_columns() -> list[sa.Column[object]]:
    return [
        sa.Column("id", sa.Integer, primary_key=True, autoincrement=True),
        sa.Column("run_id", sa.String(32), sa.ForeignKey("runs.id"), nullable=False, index=True),
        sa.Column("role", sa.String(16), nullable=False),  # measured, simulated
        sa.Column("measured", sa.Text, nullable=False),
        sa.Column("simulated", sa.Text, nullable=False),
        sa.Column("wall_s", sa.Float, nullable=False),
        sa.Column("channels_json", sa.Text, nullable=False),  # TheilResult per channel
    ]


def _version_columns() -> list[sa.Column[object]]:
    return [sa.Column("version", sa.Integer, primary_key=True)]


#: table name -> (columns factory, the version that created it), in creation order
TABLES: dict[str, tuple[Callable[[], list[sa.Column[object]]], int]] = {
    "schema_version": (_version_columns, 1),
    "runs": (_runs_columns, 1),
    "verdicts": (_verdict_columns, 1),
    "modes": (_mode_columns, 1),
    "files": (_file_columns, 1),
    "comparisons": (_comparison_columns, 2),
}


def _since(column: sa.Column[object]) -> int:
    return int(column.info.get("since", 1))


def tables_at(version: int) -> sa.MetaData:
    """The layout of schema ``version``: its tables with the columns they had then."""
    metadata = sa.MetaData()
    for name, (columns, created) in TABLES.items():
        if created <= version:
            sa.Table(name, metadata, *[c for c in columns() if _since(c) <= version])
    return metadata


#: the current layout, the one queries are written against
METADATA = tables_at(SCHEMA_VERSION)
RUNS = METADATA.tables["runs"]
VERDICTS = METADATA.tables["verdicts"]
MODES = METADATA.tables["modes"]
FILES = METADATA.tables["files"]
COMPARISONS = METADATA.tables["comparisons"]
VERSION = METADATA.tables["schema_version"]


def migrate_step(connection: sa.Connection, version: int) -> None:
    """Bring a catalog at ``version - 1`` to ``version`` (inside the caller's transaction)."""
    target = tables_at(version)
    dialect = connection.dialect
    for name, (_columns, created) in TABLES.items():
        if created == version:
            target.tables[name].create(connection)
        elif created < version:
            for column in target.tables[name].columns:
                if _since(column) == version:
                    ddl = sa.schema.CreateColumn(column).compile(dialect=dialect)
                    connection.exec_driver_sql(f"ALTER TABLE {name} ADD COLUMN {ddl}")
    connection.execute(sa.delete(VERSION))
    connection.execute(sa.insert(VERSION).values(version=version))


def current_version(connection: sa.Connection) -> int:
    """The catalog's schema version; 0 for an empty database."""
    if not sa.inspect(connection).has_table("schema_version"):
        return 0
    value = connection.execute(sa.select(sa.func.max(VERSION.c.version))).scalar()
    return int(value or 0)


def migrate(connection: sa.Connection, up_to: int = SCHEMA_VERSION) -> int:
    """Apply every step from the catalog's version to ``up_to``; returns the version before."""
    before = current_version(connection)
    for version in range(before + 1, up_to + 1):
        migrate_step(connection, version)
    return before
