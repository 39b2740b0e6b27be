"""TTOBench sources: a train, track or journey given as a path, a shipped id or a dict, read
into a checked JSON object; the ids shipped in ``limetime_env/data/ttobench``."""

from __future__ import annotations

import json
from collections.abc import Mapping
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

KINDS = ("tracks", "trains", "journeys")
"""The three TTOBench libraries, as folder names."""


@dataclass(frozen=True)
class _Source:
    data: dict[str, Any]
    name: str  # for messages: the file path, "shipped <kind> <id>" or "<dict>"
    file: str  # for metadata: the path, the package-relative path or "<track dict>" etc.
    path: Path | None = None


def list_shipped() -> dict[str, list[str]]:
    """The ids of the TTOBench files shipped with the package, by kind.

    Returns:
        ``{"tracks": [...], "trains": [...], "journeys": [...]}``, each sorted; an id is the
        file stem, which equals the file's ``metadata.id``.
    """
    root = resources.files("limetime_env").joinpath("data/ttobench")
    return {
        kind: sorted(p.name[:-5] for p in root.joinpath(kind).iterdir() if p.name.endswith(".json"))
        for kind in KINDS
    }


def _load(obj: object, kind: str) -> _Source:
    """Read a TTOBench file given as a dict, a path or a shipped id (``ttobench:`` optional)."""
    if isinstance(obj, Mapping):
        return _Source(dict(obj), name=f"<{kind[:-1]} dict>", file=f"<{kind[:-1]} dict>")
    if not isinstance(obj, str | Path):
        raise ValueError(
            f"a TTOBench {kind[:-1]} must be a path, a shipped id or a dict, got {obj!r}"
        )
    text = str(obj).removeprefix("ttobench:") if isinstance(obj, str) else str(obj)
    shipped = list_shipped()[kind]
    if isinstance(obj, str) and text in shipped:
        rel = f"data/ttobench/{kind}/{text}.json"
        raw = resources.files("limetime_env").joinpath(rel).read_text()
        return _parse_json(raw, name=f"shipped {kind[:-1]} {text}", file=f"limetime_env/{rel}")
    path = Path(text)
    if not path.is_file():
        raise ValueError(
            f"unknown TTOBench {kind[:-1]} {text!r}: not a file and not a shipped id; shipped "
            f"{kind}: {', '.join(shipped)}"
        )
    return _parse_json(path.read_text(), name=str(path), file=str(path), path=path)


def _parse_json(raw: str, name: str, file: str, path: Path | None = None) -> _Source:
    try:
        data = json.loads(raw)
    except json.JSONDecodeError as err:
        raise ValueError(f"{name}: not valid JSON ({err})") from None
    if not isinstance(data, dict):
        raise ValueError(f"{name}: a TTOBench file must be a JSON object, got {data!r:.60}")
    return _Source(data, name=name, file=file, path=path)


def _metadata(src: _Source, *required: str) -> dict[str, Any]:
    """``metadata`` with its required string fields checked (READMEs: ``id``, ``library
    version``, and for journeys ``associated track``)."""
    meta = src.data.get("metadata")
    if not isinstance(meta, dict):
        raise ValueError(f"{src.name}: missing required field 'metadata' (an object with 'id')")
    for key in ("id", "library version", *required):
        value = meta.get(key)
        if not isinstance(value, str) or not value.strip():
            raise ValueError(
                f"{src.name}: 'metadata.{key}' is required and must be a non-empty string, "
                f"got {value!r}"
            )
    return meta
