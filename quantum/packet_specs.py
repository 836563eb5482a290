"""The packets of a coherent superposition as the user writes them, and their validation.

One packet is a :class:`PacketSpec`: centre ``at`` (a chart point u¹ u², or x y z on a mesh file),
``heading`` (radians from e_1 toward e_2 at the centre), ``wavenumber`` k, ``width`` Δ,
``amplitude`` A ≥ 0 and ``phase`` φ (radians; what φ is relative to is fixed by the anchoring of
:mod:`.superposition`). Two written forms, parsed here so that a command line only calls them:

* one option per packet, KEY=VALUE tokens (:func:`parse_packet_option`)::

      --packet at=-4,4.5 heading=0 wavenumber=15 width=1 phase=pi/4 amplitude=1

  ``at`` is required; the others default to the command's own --heading, --wavenumber,
  --width (passed as ``defaults``), amplitude 1 and phase 0. Numbers may be safe formulas
  (``pi/4``, ``asin(3/4)``).
* a packet list file, JSON (:func:`read_packet_file`)::

      {"reference": [3.14159, 4.0],
       "packets": [{"at": [-4, 4.5], "heading": 0, "wavenumber": 15, "width": 1,
                    "phase": 0, "amplitude": 1},
                   {"at": [-4, -4.5], "heading": 0, "wavenumber": 15, "width": 1,
                    "phase": "pi/2"}]}

  (or a bare list of packet objects); the same keys and defaults, numbers or formula strings.

Every bad entry is refused with one line naming the packet (numbered from 1) and the key:
an empty list, an unknown or repeated key, a missing centre, a non-finite number, a width
≤ 0, a negative amplitude, all amplitudes zero. :func:`check_packet_clearance` refuses packets
that start closer than six widths to a Dirichlet wall or a seam (distances supplied by the
caller, who knows the geometry).
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .packet_resolution import PacketError

__all__ = ["SuperpositionError", "PacketSpec", "PACKET_KEYS", "MIN_CLEARANCE_WIDTHS",
           "check_packets", "parse_packet_option", "packets_from_json", "read_packet_file",
           "check_packet_clearance"]

PACKET_KEYS = ("at", "heading", "wavenumber", "width", "amplitude", "phase")
# the command line's bound on --wavenumber and --width (commands.common.MAGNITUDES): a packet
# given in a list must not escape the range its single-packet flags have
MAX_MAGNITUDE = 1e6
# the rule: a Gaussian's tail at 6Δ is e^{-18} ≈ 1.5e-8 of its peak in |ψ|², below the
# 1e-2-fringe accuracy the interference runs need by six orders
MIN_CLEARANCE_WIDTHS = 6.0


class SuperpositionError(PacketError):
    """A superposition of packets that cannot be built (one-line message)."""


def _number(name: str, value: object) -> float:
    """A finite float from a number or a safe formula string, else SuperpositionError."""
    from curvedspin.classical.formula_syntax import FormulaError, parse_number

    if isinstance(value, bool) or not isinstance(value, int | float | str):
        raise SuperpositionError(f"{name} must be a number, got {value!r}")
    try:
        v = float(parse_number(value, name))
    except (FormulaError, OverflowError, ValueError):
        raise SuperpositionError(f"{name} must be a finite number, got {value!r}") from None
    if not math.isfinite(v):
        raise SuperpositionError(f"{name} must be finite, got {value!r}")
    return v


@dataclass(frozen=True)
class PacketSpec:
    """One packet of a superposition (module docstring); validated on construction.

    Parameters
    ----------
    at : tuple of float
        The centre: u¹ u² (a chart point) or x y z (a mesh file).
    width : float
        Δ > 0 (required: no default).
    heading, wavenumber : float
        As for :func:`~.packets.gaussian_packet`.
    amplitude : float
        A ≥ 0, the weight of the unit-norm packet.
    phase : float
        φ in radians.
    """

    at: tuple[float, ...]
    width: float
    heading: float = 0.0
    wavenumber: float = 0.0
    amplitude: float = 1.0
    phase: float = 0.0

    def __post_init__(self) -> None:
        try:
            at = tuple(_number("at", x) for x in self.at)
        except TypeError:
            raise SuperpositionError(f"at must be 2 or 3 numbers, got {self.at!r}") from None
        if len(at) not in (2, 3):
            raise SuperpositionError(f"at must be 2 (u1,u2) or 3 (x,y,z on a mesh file) "
                                     f"numbers, got {len(at)}")
        object.__setattr__(self, "at", at)
        for key in PACKET_KEYS[1:]:
            object.__setattr__(self, key, _number(key, getattr(self, key)))
        if not self.width > 0:
            raise SuperpositionError(f"width must be positive, got {self.width:g}")
        if self.amplitude < 0:
            raise SuperpositionError(f"amplitude must be ≥ 0 (the phase carries the sign), "
                                     f"got {self.amplitude:g}")
        for key in ("wavenumber", "width", "amplitude"):
            if abs(getattr(self, key)) > MAX_MAGNITUDE:
                raise SuperpositionError(f"{key} {getattr(self, key):g}: at most "
                                         f"{MAX_MAGNITUDE:g} in size")

    @property
    def direction(self) -> np.ndarray:
        """ĥ = (cos heading, sin heading), in the centre's frame."""
        return np.array([math.cos(self.heading), math.sin(self.heading)])

    def to_dict(self) -> dict:
        """{at, heading, wavenumber, width, amplitude, phase}: JSON-ready."""
        return {"at": list(self.at), "heading": self.heading, "wavenumber": self.wavenumber,
                "width": self.width, "amplitude": self.amplitude, "phase": self.phase}

    @classmethod
    def from_dict(cls, entry: Mapping, defaults: Mapping | None = None) -> PacketSpec:
        """A packet from a mapping of :data:`PACKET_KEYS` (missing keys from ``defaults``,
        then the class defaults); refuses unknown keys and a missing ``at``."""
        if not isinstance(entry, Mapping):
            raise SuperpositionError(f"a packet is an object of {', '.join(PACKET_KEYS)}, "
                                     f"got {type(entry).__name__}")
        unknown = [k for k in entry if k not in PACKET_KEYS]
        if unknown:
            raise SuperpositionError(f"unknown key {unknown[0]!r} (keys: "
                                     f"{', '.join(PACKET_KEYS)})")
        merged = {k: v for k, v in (defaults or {}).items() if v is not None}
        merged.update(entry)
        if "at" not in merged:
            raise SuperpositionError("at is missing (the centre: at=U1,U2)")
        if "width" not in merged:
            raise SuperpositionError("width is missing (width=W)")
        at = merged.pop("at")
        if isinstance(at, str):
            at = [x for x in at.replace(",", " ").split() if x]
        if not isinstance(at, Sequence) or isinstance(at, str | bytes):
            raise SuperpositionError(f"at must be a list of 2 or 3 numbers, got {at!r}")
        return cls(tuple(at), **{k: v for k, v in merged.items() if k in PACKET_KEYS})


def _numbered(index: int, exc: SuperpositionError) -> SuperpositionError:
    return SuperpositionError(f"packet {index + 1}: {exc}", params=exc.params)


def check_packets(packets: Sequence[PacketSpec | Mapping]) -> tuple[PacketSpec, ...]:
    """The packets as a tuple of :class:`PacketSpec` (mappings converted), refusing an empty
    list and a zero total amplitude.

    Parameters
    ----------
    packets : sequence of PacketSpec or mapping
        The packets.

    Returns
    -------
    tuple of PacketSpec

    Raises
    ------
    SuperpositionError
        One line naming the packet (from 1) at fault.
    """
    if isinstance(packets, PacketSpec | Mapping | str) or not isinstance(packets, Sequence):
        raise SuperpositionError("packets must be a list of packets")
    if len(packets) == 0:
        raise SuperpositionError("no packets: give at least one")
    out = []
    for i, p in enumerate(packets):
        try:
            out.append(p if isinstance(p, PacketSpec) else PacketSpec.from_dict(p))
        except SuperpositionError as exc:
            raise _numbered(i, exc) from None
    if len({len(p.at) for p in out}) > 1:
        raise SuperpositionError("the packets' centres mix chart points (2 numbers) and R³ "
                                 "points (3 numbers)")
    if not sum(p.amplitude for p in out) > 0:
        raise SuperpositionError("the total amplitude is zero: give some packet an amplitude "
                                 "> 0")
    return tuple(out)


def parse_packet_option(tokens: str | Sequence[str], index: int = 0,
                        defaults: Mapping | None = None) -> PacketSpec:
    """One ``--packet`` option: KEY=VALUE tokens (a list, or one string split on spaces).

    Parameters
    ----------
    tokens : str or sequence of str
        ``at=U1,U2 heading=H wavenumber=K width=W phase=P amplitude=A``.
    index : int
        The packet's position (0-based), named in errors as ``packet index+1``.
    defaults : mapping, optional
        Values for keys the option leaves out (the command's --heading, --wavenumber,
        --width; None values are ignored).

    Returns
    -------
    PacketSpec

    Raises
    ------
    SuperpositionError
        A token that is not KEY=VALUE, a repeated or unknown key, a bad number.
    """
    if isinstance(tokens, str):
        tokens = tokens.split()
    entry: dict[str, str] = {}
    try:
        if not tokens:
            raise SuperpositionError("empty: give at=U1,U2 and optionally heading=, "
                                     "wavenumber=, width=, phase=, amplitude=")
        for tok in tokens:
            key, eq, value = str(tok).partition("=")
            key = key.strip()
            if not eq or not key or not value.strip():
                raise SuperpositionError(f"{tok!r} is not KEY=VALUE (keys: "
                                         f"{', '.join(PACKET_KEYS)})")
            if key in entry:
                raise SuperpositionError(f"{key} given twice")
            entry[key] = value.strip()
        return PacketSpec.from_dict(entry, defaults)
    except SuperpositionError as exc:
        raise _numbered(index, exc) from None


def packets_from_json(data: object, defaults: Mapping | None = None
                      ) -> tuple[tuple[PacketSpec, ...], tuple[float, ...] | None]:
    """(packets, reference) from parsed JSON: {"packets": [...], "reference": [...]} or a
    bare list of packet objects (module docstring)."""
    reference = None
    if isinstance(data, Mapping):
        unknown = [k for k in data if k not in ("packets", "reference")]
        if unknown:
            raise SuperpositionError(f"unknown key {unknown[0]!r} in the packet list (keys: "
                                     "packets, reference)")
        if "packets" not in data:
            raise SuperpositionError("the packet list has no \"packets\"")
        ref = data.get("reference")
        if ref is not None:
            if not isinstance(ref, list) or len(ref) not in (2, 3):
                raise SuperpositionError("reference must be a list of 2 or 3 numbers, got "
                                         f"{ref!r}")
            reference = tuple(_number("reference", x) for x in ref)
        data = data["packets"]
    if not isinstance(data, list):
        raise SuperpositionError("the packet list must be a JSON list of packet objects")
    if not data:
        raise SuperpositionError("no packets: give at least one")
    out = []
    for i, entry in enumerate(data):
        try:
            out.append(PacketSpec.from_dict(entry, defaults))
        except SuperpositionError as exc:
            raise _numbered(i, exc) from None
    packets = check_packets(out)
    if reference is not None and len(reference) != len(packets[0].at):
        raise SuperpositionError(f"reference has {len(reference)} numbers, the centres "
                                 f"{len(packets[0].at)}")
    return packets, reference


def read_packet_file(path: str | Path, defaults: Mapping | None = None
                     ) -> tuple[tuple[PacketSpec, ...], tuple[float, ...] | None]:
    """(packets, reference) from a JSON packet list file (module docstring).

    Parameters
    ----------
    path : str or Path
        The file.
    defaults : mapping, optional
        As for :func:`parse_packet_option`.

    Returns
    -------
    tuple
        (tuple of PacketSpec, reference point or None).

    Raises
    ------
    SuperpositionError
        A missing or unreadable file, invalid JSON (with its line), or a bad entry.
    """
    p = Path(path)
    if not p.is_file():
        raise SuperpositionError(f"packet list {p}: no such file")
    try:
        text = p.read_text(encoding="utf-8")
        data = json.loads(text)
    except (OSError, UnicodeDecodeError) as exc:
        raise SuperpositionError(f"packet list {p}: cannot read it ({exc.__class__.__name__})"
                                 ) from None
    except json.JSONDecodeError as exc:
        raise SuperpositionError(f"packet list {p}: not JSON (line {exc.lineno}: {exc.msg})"
                                 ) from None
    except RecursionError:
        raise SuperpositionError(f"packet list {p}: nested too deeply") from None
    try:
        return packets_from_json(data, defaults)
    except SuperpositionError as exc:
        raise SuperpositionError(f"packet list {p}: {exc}") from None


def check_packet_clearance(widths: Sequence[float] | Sequence[PacketSpec],
                           distances: Mapping[str, Sequence[float]],
                           min_widths: float = MIN_CLEARANCE_WIDTHS) -> None:
    """Refuse packets that start closer than ``min_widths`` widths to a wall or a seam.

    Parameters
    ----------
    widths : sequence of float or of PacketSpec
        The packets' widths Δ_k (or the packets).
    distances : mapping of str to sequence of float
        For each obstacle (its name as the message should say it: "the cap", "the seam
        behind the apex", "the outer wall"), the geodesic distance from each packet's centre
        to it (the caller computes them: it knows the geometry).
    min_widths : float
        The clearance required, in widths (default :data:`MIN_CLEARANCE_WIDTHS` = 6).

    Raises
    ------
    SuperpositionError
        One line: the first packet too close, its distance in widths and the obstacle.
    """
    w = [p.width if isinstance(p, PacketSpec) else _number("width", p) for p in widths]
    for name, dist in distances.items():
        d = list(dist)
        if len(d) != len(w):
            raise SuperpositionError(f"{len(d)} distances to {name} for {len(w)} packets")
        for k, (dk, wk) in enumerate(zip(d, w, strict=True)):
            dk = _number(f"packet {k + 1}'s distance to {name}", dk)
            if dk < min_widths * wk:
                where = "is inside or on" if dk <= 0 else f"starts {dk / wk:.3g} widths from"
                raise SuperpositionError(
                    f"packet {k + 1} {where} {name} (distance {dk:.4g}, width {wk:.4g}): "
                    f"packets must start at least {min_widths:g} widths from it, or their "
                    "tails spoil the picture; move it or narrow it")
