"""Torque × RPM efficiency map of motor and inverter (thesis §2.2, SPEC §4).

A map has ``q + 1`` torque edges and ``w + 1`` RPM edges; cell ``(a, b)`` covers
``torque_edges[a] ≤ TRQ < torque_edges[a+1]`` and ``rpm_edges[b] ≤ RPM < rpm_edges[b+1]``.
Rows whose torque lies below zero are *regeneration* rows: there the efficiency multiplies the
(negative) wheel energy, so ``E_batt = η · E_wheel``; rows above zero are traction rows, where
``E_batt = E_wheel / η``. A row may not straddle zero. Without any regeneration row the map's
scalar ``regen_efficiency`` applies to all braking.

Values outside the table are clamped to the outermost cell: the thesis says the last RPM column
(``< 3000``) extends to ``rpm_max`` (3183 rpm at 50 m/s), and torque ``u_max r_w / i_g`` sits on the
top edge of the last row (SPEC §4).

CSV format (:meth:`EfficiencyMap.to_csv`)::

    # limetime efficiency map: thesis-table9
    # regen_efficiency,0.85
    torque_lo_Nm,torque_hi_Nm,0-600,600-1200,1200-1800,1800-2400,2400-3000
    -45000,0,0.85,0.85,0.85,0.85,0.85
    0,15000,0.85,0.90,0.92,0.92,0.92
    ...

Each data row is one torque row: its lower and upper torque edge, then one efficiency in (0, 1]
per RPM column; the header names the RPM column edges ``lo-hi``. Rows must tile the torque axis
without gaps; columns must tile the RPM axis.
"""

from __future__ import annotations

import csv
import io
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path

import numpy as np

from limetime_env import _validate as check


@dataclass(frozen=True)
class EfficiencyMap:
    """A piecewise-constant efficiency table over torque [N·m] and motor speed [rpm].

    Attributes:
        name: Identifier, e.g. ``"thesis-table9"``.
        torque_edges: ``q + 1`` strictly increasing torque edges [N·m].
        rpm_edges: ``w + 1`` strictly increasing RPM edges, the first ≥ 0.
        efficiency: ``q × w`` efficiencies in (0, 1] (tuple of rows).
        regen_efficiency: Efficiency of braking when the map has no row below zero torque,
            in [0, 1] (0: friction braking only).
        description: Free text: source and conventions.
    """

    name: str
    torque_edges: tuple[float, ...]
    rpm_edges: tuple[float, ...]
    efficiency: tuple[tuple[float, ...], ...]
    regen_efficiency: float = 1.0
    description: str = field(default="", compare=False)

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        check.text("EfficiencyMap.name", self.name)
        trq = check.strictly_increasing("EfficiencyMap.torque_edges", self.torque_edges)
        rpm = check.strictly_increasing("EfficiencyMap.rpm_edges", self.rpm_edges)
        if rpm[0] < 0:
            raise ValueError(f"EfficiencyMap.rpm_edges[0] must be >= 0, got {rpm[0]:g}")
        for a in range(len(trq) - 1):
            if trq[a] < 0 < trq[a + 1]:
                raise ValueError(
                    f"EfficiencyMap torque row {a} [{trq[a]:g}, {trq[a + 1]:g}) straddles zero; "
                    "split it at 0 so that regeneration and traction rows are separate"
                )
        table = check.finite_array("EfficiencyMap.efficiency", self.efficiency, ndim=2)
        shape = (len(trq) - 1, len(rpm) - 1)
        if table.shape != shape:
            raise ValueError(
                f"EfficiencyMap.efficiency has shape {table.shape}, but the edges need "
                f"{shape} (torque rows × RPM columns)"
            )
        bad = (table <= 0) | (table > 1)
        if bad.any():
            a, b = (int(i) for i in np.argwhere(bad)[0])
            raise ValueError(
                f"EfficiencyMap.efficiency[{a}][{b}] must be in (0, 1], got {table[a, b]:g}"
            )
        set_(self, "torque_edges", trq)
        set_(self, "rpm_edges", rpm)
        set_(self, "efficiency", tuple(tuple(float(x) for x in row) for row in table))
        set_(
            self,
            "regen_efficiency",
            check.in_range("EfficiencyMap.regen_efficiency", self.regen_efficiency, 0.0, 1.0),
        )

    # ------------------------------------------------------------------ views
    @property
    def shape(self) -> tuple[int, int]:
        """``(q, w)``: torque rows × RPM columns."""
        return len(self.torque_edges) - 1, len(self.rpm_edges) - 1

    @property
    def table(self) -> np.ndarray:
        """The efficiency table as a read-only ``q × w`` array."""
        arr = np.array(self.efficiency, dtype=float)
        arr.setflags(write=False)
        return arr

    @property
    def regen_rows(self) -> np.ndarray:
        """Boolean mask of the rows below zero torque."""
        return np.asarray(self.torque_edges[1:]) <= 0.0

    @property
    def has_regen_rows(self) -> bool:
        """Whether braking efficiency comes from the table (else ``regen_efficiency``)."""
        return bool(self.regen_rows.any())

    # ------------------------------------------------------------------ lookup
    def row(self, torque: float | np.ndarray) -> np.ndarray:
        """Torque row index of each torque (clamped to the table)."""
        idx = np.searchsorted(self.torque_edges, torque, side="right") - 1
        return np.clip(idx, 0, self.shape[0] - 1)

    def column(self, rpm: float | np.ndarray) -> np.ndarray:
        """RPM column index of each motor speed (clamped to the table)."""
        idx = np.searchsorted(self.rpm_edges, rpm, side="right") - 1
        return np.clip(idx, 0, self.shape[1] - 1)

    def lookup(self, torque: float | np.ndarray, rpm: float | np.ndarray) -> float | np.ndarray:
        """Efficiency at ``(torque, rpm)``.

        For braking torque (< 0) on a map without regeneration rows this is
        ``regen_efficiency``. Scalars in, scalar out.
        """
        trq = np.asarray(torque, dtype=float)
        rpm_ = np.asarray(rpm, dtype=float)
        if not (np.isfinite(trq).all() and np.isfinite(rpm_).all()):
            raise ValueError(f"lookup needs finite torque and rpm, got {torque!r}, {rpm!r}")
        eff = self.table[self.row(trq), self.column(rpm_)]
        if not self.has_regen_rows:
            eff = np.where(trq < 0, self.regen_efficiency, eff)
        return float(eff) if eff.ndim == 0 else eff

    # ------------------------------------------------------------------ persistence
    def to_csv(self, path: str | Path | None = None) -> str:
        """Write the map in the documented CSV format; returns the text."""
        buf = io.StringIO()
        buf.write(f"# limetime efficiency map: {self.name}\n")
        buf.write(f"# regen_efficiency,{self.regen_efficiency!r}\n")
        if self.description:
            for line in self.description.splitlines():
                buf.write(f"# description: {line}\n")
        writer = csv.writer(buf, lineterminator="\n")
        cols = [
            f"{lo:g}-{hi:g}" for lo, hi in zip(self.rpm_edges[:-1], self.rpm_edges[1:], strict=True)
        ]
        writer.writerow(["torque_lo_Nm", "torque_hi_Nm", *cols])
        for a, row in enumerate(self.efficiency):
            lo, hi = self.torque_edges[a], self.torque_edges[a + 1]
            writer.writerow([f"{lo:g}", f"{hi:g}", *(repr(x) for x in row)])
        text = buf.getvalue()
        if path is not None:
            Path(path).write_text(text)
        return text

    @classmethod
    def from_csv(cls, path: str | Path, name: str | None = None) -> EfficiencyMap:
        """Read a map written in the documented CSV format (see the module docstring)."""
        path = Path(path)
        if path.is_dir():
            raise ValueError(f"efficiency map {str(path)!r} is a folder, not a CSV file")
        try:
            text = path.read_text()
        except UnicodeDecodeError:
            raise ValueError(f"{path}: not a text (CSV) file") from None
        return cls._parse_csv(text, name or path.stem, source=str(path))

    @classmethod
    def _parse_csv(cls, text: str, name: str, source: str) -> EfficiencyMap:
        regen = 1.0
        desc: list[str] = []
        rows: list[list[str]] = []
        for line in text.splitlines():
            stripped = line.strip()
            if not stripped:
                continue
            if stripped.startswith("#"):
                body = stripped.lstrip("#").strip()
                if body.startswith("limetime efficiency map:"):
                    name = body.split(":", 1)[1].strip() or name
                elif body.startswith("regen_efficiency,"):
                    regen = check.parse_finite(f"{source}: regen_efficiency", body.split(",", 1)[1])
                elif body.startswith("description:"):
                    desc.append(body.split(":", 1)[1].strip())
                continue
            try:
                rows.append(next(csv.reader([stripped])))
            except csv.Error as err:
                raise ValueError(f"{source}: malformed CSV line {line!r} ({err})") from None
        if len(rows) < 2:
            raise ValueError(f"{source}: needs a header row and at least one torque row")
        header, data = rows[0], rows[1:]
        if len(header) < 3 or header[0] != "torque_lo_Nm" or header[1] != "torque_hi_Nm":
            raise ValueError(
                f"{source}: header must start with 'torque_lo_Nm,torque_hi_Nm' and name at "
                f"least one RPM column 'lo-hi', got {header!r}"
            )
        rpm_edges: list[float] = []
        for k, cell in enumerate(header[2:]):
            lo_hi = cell.split("-")
            if len(lo_hi) != 2:
                raise ValueError(f"{source}: RPM column {k} must read 'lo-hi', got {cell!r}")
            lo = check.parse_finite(f"{source}: RPM column {k} lower edge", lo_hi[0])
            hi = check.parse_finite(f"{source}: RPM column {k} upper edge", lo_hi[1])
            if rpm_edges and lo != rpm_edges[-1]:
                raise ValueError(
                    f"{source}: RPM column {k} starts at {lo:g} but the previous one ends at "
                    f"{rpm_edges[-1]:g}; columns must tile the RPM axis"
                )
            if not rpm_edges:
                rpm_edges.append(lo)
            rpm_edges.append(hi)
        torque_edges: list[float] = []
        table: list[list[float]] = []
        for r, row in enumerate(data):
            if len(row) != len(header):
                raise ValueError(
                    f"{source}: torque row {r} has {len(row)} cells, the header has {len(header)}"
                )
            lo = check.parse_finite(f"{source}: torque row {r} lower edge", row[0])
            hi = check.parse_finite(f"{source}: torque row {r} upper edge", row[1])
            if torque_edges and lo != torque_edges[-1]:
                raise ValueError(
                    f"{source}: torque row {r} starts at {lo:g} but the previous one ends at "
                    f"{torque_edges[-1]:g}; rows must tile the torque axis"
                )
            if not torque_edges:
                torque_edges.append(lo)
            torque_edges.append(hi)
            table.append(
                [
                    check.parse_finite(f"{source}: efficiency[{r}][{b}]", x)
                    for b, x in enumerate(row[2:])
                ]
            )
        return cls(
            name=name,
            torque_edges=tuple(torque_edges),
            rpm_edges=tuple(rpm_edges),
            efficiency=tuple(tuple(r) for r in table),
            regen_efficiency=regen,
            description="\n".join(desc),
        )

    @classmethod
    def preset(cls, name: str) -> EfficiencyMap:
        """A shipped map: ``thesis-table9`` (case study) or ``thesis-table2`` (dummy)."""
        check.choice("efficiency map preset", name, preset_names())
        text = resources.files("limetime_env").joinpath(f"data/maps/{name}.csv").read_text()
        return cls._parse_csv(text, name, source=f"preset {name}")

    @classmethod
    def load(cls, name_or_path: str | Path) -> EfficiencyMap:
        """A preset name or a CSV path."""
        if str(name_or_path) in preset_names():
            return cls.preset(str(name_or_path))
        path = Path(name_or_path)
        if not path.is_file():
            raise ValueError(
                f"efficiency map {str(name_or_path)!r} is neither a preset "
                f"({', '.join(preset_names())}) nor an existing CSV file"
            )
        return cls.from_csv(path)


def preset_names() -> list[str]:
    """Names accepted by :meth:`EfficiencyMap.preset`."""
    folder = resources.files("limetime_env").joinpath("data/maps")
    return sorted(p.name[:-4] for p in folder.iterdir() if p.name.endswith(".csv"))
