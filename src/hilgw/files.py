"""Reading the files a user names, safely: bounded in size, in alias expansion and in depth.

Every profile, scenario, CSV record and model file goes through :func:`read_text_file`,
so a directory, ``/dev/zero``, a FIFO, a multi-gigabyte file or a file that is not UTF-8
gives one :class:`~hilgw.errors.ConfigError` naming the file (and, for bad bytes, the
offset and line) instead of a traceback, a hang or a MemoryError. The size is checked
with ``stat`` before anything is read, and at most ``max_bytes + 1`` bytes are read, so a
file whose ``stat`` size lies (``/proc``) cannot get past the cap either.

YAML goes through :class:`BoundedYamlLoader`: anchors and aliases are allowed (a YAML
feature people use), but the nodes the aliases add when expanded are counted and capped
(:data:`MAX_ALIAS_NODES`), and so is the nesting depth. A "billion laughs" document
(a kilobyte that expands to 10^9 nodes) is refused while it is being parsed, in
milliseconds; without the cap, composing it is cheap but every later walk over the data
(line numbers, parameter substitution, validation) expands it until memory runs out.

Output paths are checked before a run starts (:func:`check_output_file`,
:func:`check_output_dir`), so a ``--out`` that names a file does not fail after an hour.
"""

from __future__ import annotations

import codecs
import csv
import os
import stat
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import yaml

from hilgw.errors import ConfigError

KIB = 1024
MIB = 1024 * KIB
#: a device profile: the bundled ones are < 30 KiB
MAX_PROFILE_BYTES = 1 * MIB
#: a scenario file (each file of an ``extends`` chain): the bundled ones are < 4 KiB
MAX_SCENARIO_BYTES = 1 * MIB
#: small generated or hand-written files: model XML, load CSV, DBC, register map
MAX_CONFIG_BYTES = 4 * MIB
#: a CSV time series (``compare``, ``replay``, ``identify``): a day at 0.1 s in run.csv
#: layout is ~400 MB; 256 MiB keeps a whole read well inside a test PC's memory
MAX_RECORD_BYTES = 256 * MIB
#: nodes that YAML aliases may add when expanded, over the whole document
MAX_ALIAS_NODES = 10_000
#: nesting depth of YAML collections (deeper documents overflow the parser's recursion)
MAX_YAML_DEPTH = 64

_KINDS = (
    (stat.S_ISCHR, "a character device"),
    (stat.S_ISBLK, "a block device"),
    (stat.S_ISFIFO, "a named pipe"),
    (stat.S_ISSOCK, "a socket"),
)


def size_text(n_bytes: int) -> str:
    """A byte count as people read it: ``512 B``, ``3.2 KiB``, ``256 MiB``, ``8 GiB``."""
    if n_bytes < 1024:
        return f"{n_bytes} B"
    value = float(n_bytes)
    for unit in ("KiB", "MiB"):
        value /= 1024
        if value < 1024:
            return f"{value:.1f}".removesuffix(".0") + f" {unit}"
    return f"{value / 1024:.1f}".removesuffix(".0") + " GiB"


def read_text_file(path: Path, what: str, max_bytes: int, fallback: str | None = None) -> str:
    """The UTF-8 text of the regular file ``path`` (a leading BOM dropped).

    ``what`` names the kind of file in messages ("profile", "CSV record"); ``fallback``
    is the encoding of files that are not UTF-8 by convention (DBC files are cp1252, as
    Vector tools and our own export write them). Raises
    :class:`ConfigError` with ``source`` = the path when the file is missing, not a
    regular file, larger than ``max_bytes``, unreadable or not UTF-8.
    """
    source = str(path)
    try:
        info = path.stat()
    except FileNotFoundError:
        raise ConfigError(f"no such {what} file", source=source) from None
    except OSError as exc:
        raise ConfigError(f"cannot read the {what}: {exc.strerror or exc}", source=source) from exc
    if stat.S_ISDIR(info.st_mode):
        raise ConfigError(f"is a directory, expected a {what} file", source=source)
    if not stat.S_ISREG(info.st_mode):
        kind = next((name for test, name in _KINDS if test(info.st_mode)), "not a regular file")
        raise ConfigError(f"is {kind}, expected a {what} file", source=source)
    if info.st_size > max_bytes:
        raise ConfigError(_too_big(info.st_size, what, max_bytes), source=source)
    try:
        with path.open("rb") as handle:
            data = handle.read(max_bytes + 1)
    except OSError as exc:
        raise ConfigError(f"cannot read the {what}: {exc.strerror or exc}", source=source) from exc
    if len(data) > max_bytes:
        raise ConfigError(_too_big(len(data), what, max_bytes), source=source)
    if fallback is not None:
        try:
            return decode_utf8(data, source, what)
        except ConfigError:
            try:
                return data.decode(fallback)
            except UnicodeDecodeError as exc:
                raise ConfigError(
                    f"neither UTF-8 nor {fallback} text: byte 0x{data[exc.start]:02x} at "
                    f"offset {exc.start}",
                    source=source,
                ) from None
    return decode_utf8(data, source, what)


def decode_utf8(data: bytes, source: str, what: str) -> str:
    """``data`` as UTF-8 (a BOM, as spreadsheets write it, dropped); a bad byte is an error
    naming its offset and line, so the user can find it in an editor."""
    skip = len(codecs.BOM_UTF8) if data.startswith(codecs.BOM_UTF8) else 0
    try:
        return data[skip:].decode("utf-8")
    except UnicodeDecodeError as exc:
        offset = skip + exc.start
        line = data.count(b"\n", 0, offset) + 1
        raise ConfigError(
            f"not UTF-8 text: byte 0x{data[offset]:02x} at offset {offset} (line {line}); "
            f"save the {what} as UTF-8",
            source=source,
        ) from None


def _too_big(n_bytes: int, what: str, max_bytes: int) -> str:
    return f"{size_text(n_bytes)} is larger than the {size_text(max_bytes)} a {what} may have"


def csv_rows(
    path: Path, what: str, max_bytes: int = MAX_RECORD_BYTES
) -> Iterator[tuple[int, list[str]]]:
    """(line number, fields) of each non-empty row of the CSV file ``path``.

    The file is read with :func:`read_text_file` and split into lines lazily, so a
    large record is held once as text and once as the caller's numbers, never as a list
    of every row's strings. A malformed row is a ConfigError naming its line.
    """
    text = read_text_file(path, what, max_bytes)
    reader = csv.reader(_lines(text))
    while True:
        try:
            row = next(reader)
        except StopIteration:
            return
        except csv.Error as exc:
            raise ConfigError(
                f"line {reader.line_num}: not a CSV row ({exc})", source=str(path)
            ) from None
        if row:
            yield reader.line_num, row


def _lines(text: str) -> Iterator[str]:
    """The lines of ``text`` with their endings, one at a time (no list of all lines)."""
    start = 0
    while start < len(text):
        end = text.find("\n", start)
        stop = len(text) if end < 0 else end + 1
        yield text[start:stop]
        start = stop


def check_output_file(path: Path, option: str) -> None:
    """Refuse an output file path that cannot be written: a directory, or a missing or
    read-only folder. Checked before the work that produces the file starts."""
    if path.is_dir():
        raise ConfigError(f"{path} is a directory, expected a file name", source=option)
    if path.exists() and not os.access(path, os.W_OK):
        raise ConfigError(f"{path} is not writable", source=option)
    folder = path.parent
    if not folder.is_dir():
        what = "is not a directory" if folder.exists() else "does not exist"
        raise ConfigError(f"the folder {folder} of {path} {what}", source=option)
    if not path.exists() and not os.access(folder, os.W_OK):
        raise ConfigError(f"the folder {folder} of {path} is not writable", source=option)


def check_output_dir(path: Path, option: str) -> None:
    """Refuse an output folder path that cannot be created or written: an existing file,
    or a location under a file or a read-only folder (missing folders are created later)."""
    if path.exists() and not path.is_dir():
        raise ConfigError(f"{path} is a file, expected a folder", source=option)
    existing = path
    while not existing.exists():
        if existing.parent == existing:
            break
        existing = existing.parent
    if not existing.is_dir():
        raise ConfigError(f"{path} lies under {existing}, which is a file", source=option)
    if not os.access(existing, os.W_OK | os.X_OK):
        raise ConfigError(f"{existing} is not writable", source=option)


class BoundedYamlLoader(yaml.SafeLoader):
    """PyYAML's safe loader with a cap on what aliases expand to and on nesting depth.

    Each composed node's expanded size (itself plus every node under it, aliases
    expanded) is kept; every alias adds its target's size to a document-wide count,
    which may not pass :data:`MAX_ALIAS_NODES`. An alias to a node that is still being
    composed (a recursive structure) is refused too: nothing downstream can walk it.
    """

    def __init__(self, stream: str) -> None:
        super().__init__(stream)
        self._expanded: dict[int, int] = {}
        self._alias_nodes = 0
        self._depth = 0

    def compose_node(self, parent: yaml.Node | None, index: Any) -> yaml.Node | None:
        mark = self.peek_event().start_mark  # type: ignore[no-untyped-call]
        if self.check_event(yaml.AliasEvent):
            node = super().compose_node(parent, index)
            size = self._expanded.get(id(node))
            if size is None:
                raise yaml.composer.ComposerError(
                    None, None, "an alias refers to the collection that contains it", mark
                )
            self._alias_nodes += size
            if self._alias_nodes > MAX_ALIAS_NODES:
                raise yaml.composer.ComposerError(
                    None,
                    None,
                    f"aliases expand to more than {MAX_ALIAS_NODES} nodes (a 'billion "
                    "laughs' document?); write the values out or use step groups",
                    mark,
                )
            return node
        self._depth += 1
        if self._depth > MAX_YAML_DEPTH:
            raise yaml.composer.ComposerError(
                None, None, f"collections nest deeper than {MAX_YAML_DEPTH} levels", mark
            )
        node = super().compose_node(parent, index)
        self._depth -= 1
        if node is None:
            return None
        if isinstance(node, yaml.SequenceNode):
            children: list[yaml.Node] = list(node.value)
        elif isinstance(node, yaml.MappingNode):
            children = [part for pair in node.value for part in pair]
        else:
            children = []
        self._expanded[id(node)] = 1 + sum(self._expanded.get(id(c), 1) for c in children)
        return node


def yaml_error(exc: yaml.YAMLError, source: str) -> ConfigError:
    """A YAML syntax (or bound) error as a ConfigError naming the file, line and column."""
    mark = getattr(exc, "problem_mark", None)
    where = f"line {mark.line + 1}, column {mark.column + 1}" if mark else ""
    problem = getattr(exc, "problem", None) or str(exc)
    return ConfigError(f"invalid YAML: {problem}", source=source, field=where)


def compose_yaml(text: str, source: str) -> tuple[yaml.Node | None, Any]:
    """The root node of a YAML document and the data constructed from it, both bounded."""
    loader = BoundedYamlLoader(text)
    try:
        node = loader.get_single_node()
        data = None if node is None else loader.construct_document(node)
    except yaml.YAMLError as exc:
        raise yaml_error(exc, source) from exc
    finally:
        loader.dispose()
    return node, data
