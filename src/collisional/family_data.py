"""Loaders for family data: libraries of simulated SFDs, observed family SFDs and member lists.

* Simulated SFDs: a folder of Durda et al. (2007) ``Basalt_<v km/s>_<phi deg>_<log10 Mt/Mp>.sfd``
  files (D = 100 km basalt targets) read with :func:`fits.sfd.read_cumulative_sfd`, or fragment
  diameters from any other source (the project's own SPH catalogs) through
  :func:`run_from_fragments`. Both give :class:`SimulatedRun` records collected in an
  :class:`SFDLibrary`.
* Observed families: cumulative tables (Boulder ``.hc``), the PDS member tables of Nesvorny et
  al. (2015) (number, a_p, e_p, sin i_p, H, ...), plain ``number,H`` CSV tables, and member
  number lists joined with an H table. Absolute magnitudes become diameters through
  ``D = 1329 km / sqrt(p_V) 10^(-H/5)`` (:func:`diameter_from_h`).

Diameters are in metres everywhere.
"""
from __future__ import annotations

import csv
import io
import math
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from breakups.inputs import read_text
from breakups.tables import data_lines
from fits.sfd import CumulativeSFD, cumulative, read_cumulative_sfd
from fits.units import in_range, positive, to_si

#: Target diameter of the Durda et al. (2007) runs [m].
DURDA_TARGET_DIAMETER = 100e3

#: ``Basalt_<v km/s>_<phi deg>_<log10(M_target/m_projectile)>.sfd``
DURDA_NAME = re.compile(
    r"^(?P<material>[A-Za-z]+)_(?P<v>\d+(?:\.\d+)?)_(?P<phi>\d+(?:\.\d+)?)_(?P<ratio>\d+(?:\.\d+)?)$")

#: A simulated SFD is taken as resolved down to the size of a fragment of this many SPH particles
#: (the smallest fragment of a run is one particle; below ~10 particles the SFD is a staircase of
#: 1-, 2-, 3-particle fragment sizes, see the Durda et al. 2007 tables below ~4 km).
RESOLUTION_PARTICLES = 10

#: 1329 km: the diameter of a body with H = 0 and geometric albedo 1 (e.g. Pravec & Harris 2007).
H_TO_D_CONSTANT = 1329e3


# ---------------------------------------------------------------------------------------------
# simulated SFDs


@dataclass(frozen=True)
class SimulatedRun:
    """One simulated breakup: its fragment SFD at simulation scale and its impact parameters.

    ``sfd`` is the cumulative N(>=D) of the fragments (first row the largest remnant) for a
    target of diameter ``d_target`` [m]; ``v_imp`` [m/s], ``phi`` [deg] (0 = head-on),
    ``log_mass_ratio`` = log10(M_target / m_projectile) and ``d_proj`` [m] describe the impact
    (NaN when unknown). ``resolution`` [m] is the smallest diameter at which the SFD is trusted;
    NaN means the size of a :data:`RESOLUTION_PARTICLES`-particle fragment, taking the smallest
    fragment of the table as one particle.
    """

    name: str
    sfd: CumulativeSFD
    d_target: float
    v_imp: float = math.nan
    phi: float = math.nan
    log_mass_ratio: float = math.nan
    d_proj: float = math.nan
    source: str = ""
    resolution: float = math.nan

    def __post_init__(self):
        if not self.name:
            raise ValueError("a simulated run needs a name")
        object.__setattr__(self, "d_target", float(positive(self.d_target, "m", "d_target")))
        if self.sfd.diameter[0] > 1.05 * self.d_target:  # digitised SFDs: up to 1 % over
            raise ValueError(f"run {self.name!r}: largest fragment {self.sfd.diameter[0]:g} m is larger "
                             f"than the target (d_target = {self.d_target:g} m)")

    @property
    def largest_remnant(self) -> float:
        """Diameter of the largest body of the run [m]."""
        return float(self.sfd.diameter[0])

    @property
    def resolved_diameter(self) -> float:
        """Smallest diameter [m] down to which the simulated SFD is used (see ``resolution``)."""
        if math.isfinite(self.resolution):
            return float(self.resolution)
        return float(self.sfd.diameter[-1] * RESOLUTION_PARTICLES ** (1.0 / 3.0))

    def parameters(self) -> dict:
        """Impact parameters of the run in SI (v_imp [m/s], phi [deg], d_proj [m], d_target [m])."""
        return {"v_imp": self.v_imp, "phi": self.phi, "log_mass_ratio": self.log_mass_ratio,
                "d_proj": self.d_proj, "d_target": self.d_target}


def _projectile_from_ratio(d_target: float, log_mass_ratio: float) -> float:
    """Projectile diameter for log10(M_t/m_p) at equal densities: d = D 10^(-ratio/3)."""
    return d_target * 10.0 ** (-log_mass_ratio / 3.0)


def run_from_fragments(name: str, diameters, *, d_target, v_imp=math.nan, phi=math.nan,
                       d_proj=math.nan, log_mass_ratio=math.nan, source: str = "",
                       resolution=math.nan) -> SimulatedRun:
    """A :class:`SimulatedRun` from a list of fragment diameters [m] (e.g. an SPH/N-body catalog).

    This is the seam for the project's own runs: pass the catalog's fragment diameters and the
    scene's target diameter and impact parameters. If only one of ``d_proj`` and
    ``log_mass_ratio`` is given the other follows assuming equal target and projectile densities.
    ``resolution`` [m]: smallest trusted fragment diameter (default: a 10-particle fragment,
    the smallest fragment counting as one particle).
    """
    d_target = float(positive(d_target, "m", "d_target"))
    v_imp = float(to_si(v_imp, "m/s", "v_imp"))
    phi = float(to_si(phi, "deg", "phi"))
    d_proj = float(to_si(d_proj, "m", "d_proj"))
    log_mass_ratio = float(log_mass_ratio)
    if math.isnan(d_proj) and not math.isnan(log_mass_ratio):
        d_proj = _projectile_from_ratio(d_target, log_mass_ratio)
    elif math.isnan(log_mass_ratio) and not math.isnan(d_proj):
        log_mass_ratio = 3.0 * math.log10(d_target / d_proj)
    sfd = cumulative(diameters)
    return SimulatedRun(name, CumulativeSFD(sfd.diameter, sfd.number, source or name), d_target,
                        v_imp, phi, log_mass_ratio, d_proj, source, float(to_si(resolution, "m", "resolution")))


def read_durda_run(path, *, d_target=DURDA_TARGET_DIAMETER) -> SimulatedRun:
    """Read one Durda et al. (2007) ``.sfd`` file and parse v, phi and log10(M_t/m_p) from its name."""
    path = Path(path)
    match = DURDA_NAME.match(path.stem)
    if match is None:
        raise ValueError(f"{path.name}: name does not follow the Durda et al. (2007) pattern "
                         "<Material>_<v km/s>_<angle deg>_<log10 Mt/Mp>.sfd (e.g. Basalt_5_45_2.2.sfd)")
    ratio = float(match["ratio"])
    d_target = float(positive(d_target, "m", "d_target"))
    return SimulatedRun(path.stem, read_cumulative_sfd(path), d_target,
                        v_imp=float(match["v"]) * 1e3, phi=float(match["phi"]), log_mass_ratio=ratio,
                        d_proj=_projectile_from_ratio(d_target, ratio), source=str(path))


@dataclass(frozen=True)
class SFDLibrary:
    """An ordered collection of :class:`SimulatedRun` with unique names."""

    runs: tuple
    name: str = ""

    def __post_init__(self):
        runs = tuple(self.runs)
        if not runs:
            raise ValueError(f"SFD library {self.name!r} holds no runs")
        names = [r.name for r in runs]
        dupes = sorted({n for n in names if names.count(n) > 1})
        if dupes:
            raise ValueError(f"SFD library {self.name!r}: duplicate run names {dupes}")
        object.__setattr__(self, "runs", runs)

    def __len__(self) -> int:
        return len(self.runs)

    def __iter__(self):
        return iter(self.runs)

    @property
    def names(self) -> list[str]:
        return [r.name for r in self.runs]

    def __getitem__(self, key) -> SimulatedRun:
        if isinstance(key, (int, np.integer)):
            return self.runs[key]
        for run in self.runs:
            if run.name == key:
                return run
        raise KeyError(self._unknown_message([key]))

    def select(self, names) -> "SFDLibrary":
        """The sub-library of the runs named in ``names`` (ValueError naming any unknown run)."""
        if isinstance(names, str):
            names = [names]
        names = [Path(n).stem if str(n).endswith(".sfd") else str(n) for n in names]
        known = set(self.names)
        unknown = [n for n in names if n not in known]
        if unknown:
            raise ValueError(self._unknown_message(unknown))
        wanted = set(names)
        return SFDLibrary(tuple(r for r in self.runs if r.name in wanted), self.name)

    def _unknown_message(self, unknown) -> str:
        sample = ", ".join(self.names[:4])
        return (f"unknown run(s) {', '.join(map(repr, unknown))} in library {self.name!r} "
                f"({len(self)} runs, e.g. {sample})")


def load_sfd_library(folder, *, d_target=DURDA_TARGET_DIAMETER, pattern: str = "*.sfd") -> SFDLibrary:
    """All Durda-style ``.sfd`` files in ``folder`` as an :class:`SFDLibrary` (sorted by name).

    Every file name must follow ``<Material>_<v km/s>_<phi deg>_<log10 Mt/Mp>.sfd``; ``d_target``
    [m] is the simulated target diameter (100 km for Durda et al. 2007).
    """
    folder = Path(folder)
    if not folder.is_dir():
        raise FileNotFoundError(f"SFD library folder {str(folder)!r} does not exist")
    files = sorted(folder.glob(pattern))
    if not files:
        raise ValueError(f"SFD library folder {str(folder)!r} holds no files matching {pattern!r}")
    return SFDLibrary(tuple(read_durda_run(p, d_target=d_target) for p in files), name=str(folder))


# ---------------------------------------------------------------------------------------------
# absolute magnitudes and member lists


def diameter_from_h(h, albedo):
    """Diameter [m] from absolute magnitude H and geometric albedo p_V: D = 1329 km / sqrt(p_V) 10^(-H/5)."""
    pv = in_range(albedo, "", "albedo", 1e-3, 1.0)
    h = np.asarray(to_si(h, "mag", "H"), dtype=np.float64)
    if h.size == 0:
        raise ValueError("H must not be empty")
    if not np.all(np.isfinite(h)):
        raise ValueError(f"H must be finite, got {np.count_nonzero(~np.isfinite(h))} non-finite values")
    d = H_TO_D_CONSTANT / np.sqrt(pv) * 10.0 ** (-h / 5.0)
    return float(d) if d.ndim == 0 else d


@dataclass(frozen=True)
class MemberTable:
    """Family members (or any asteroids) with absolute magnitudes: ``number`` (int) and ``h`` [mag].

    ``a_p``, ``e_p``, ``sin_i`` (proper elements) are filled for PDS member tables, else None.
    """

    number: np.ndarray
    h: np.ndarray
    source: str = ""
    a_p: np.ndarray | None = None
    e_p: np.ndarray | None = None
    sin_i: np.ndarray | None = None

    def __len__(self) -> int:
        return self.number.size

    def diameters(self, albedo) -> np.ndarray:
        """Diameters [m] of all members for one geometric albedo."""
        return np.atleast_1d(diameter_from_h(self.h, albedo))


def read_pds_family_members(path) -> MemberTable:
    """Read a Nesvorny et al. (2015) PDS family member table (``families_2015/<id>_<name>.tab``).

    Fixed-width records: asteroid number, proper a_p [au], e_p, sin i_p, H, c (interloper
    parameter), family number, family name. Only the first five fields are used.
    """
    path = Path(path)
    numbers, cols = [], []
    for lineno, text in data_lines(path):
        parts = text.split()
        try:
            if len(parts) < 5:
                raise ValueError
            numbers.append(int(parts[0]))
            cols.append([float(x) for x in parts[1:5]])
        except ValueError as exc:
            raise ValueError(f"{path}:{lineno}: expected a PDS family member record 'number a_p e_p "
                             f"sin_i H ...' (integer asteroid number first), got {text[:60]!r}") from exc
    if not numbers:
        raise ValueError(f"{path}: no member records")
    table = np.array(cols)
    return MemberTable(np.array(numbers, dtype=np.int64), table[:, 3], str(path),
                       a_p=table[:, 0], e_p=table[:, 1], sin_i=table[:, 2])


_NUMBER_NAMES = ("number", "asteroid_number", "ast_number", "num", "id", "asteroid")
_H_NAMES = ("h", "abs_mag", "absolute_magnitude", "h_mag", "hmag")


def read_h_table(path) -> MemberTable:
    """Read a table of absolute magnitudes: ``number,H`` rows (comma, semicolon or whitespace).

    A header line is optional; with one, the columns are found by name (number/asteroid_number,
    H/abs_mag). Without, the first column is the asteroid number and the second H.
    """
    path = Path(path)
    lines = list(data_lines(path))
    if not lines:
        raise ValueError(f"{path}: no rows")

    def split(text):
        for sep in (",", ";", "\t"):
            if sep in text:
                return [p.strip() for p in text.split(sep)]
        return text.split()

    first = split(lines[0][1])
    i_num, i_h = 0, 1
    if not _is_number(first[0]):
        names = [c.lower() for c in first]
        try:
            i_num = next(names.index(n) for n in _NUMBER_NAMES if n in names)
            i_h = next(names.index(n) for n in _H_NAMES if n in names)
        except StopIteration:
            raise ValueError(f"{path}: header {first} has no asteroid-number column ({'/'.join(_NUMBER_NAMES[:2])}) "
                             f"or no H column ({'/'.join(_H_NAMES[:2])})") from None
        lines = lines[1:]
    numbers, hs = [], []
    for lineno, text in lines:
        parts = split(text)
        try:
            numbers.append(int(parts[i_num]))
            hs.append(float(parts[i_h]))
        except (IndexError, ValueError) as exc:
            raise ValueError(f"{path}:{lineno}: expected 'number,H', got {text[:60]!r}") from exc
    if not numbers:
        raise ValueError(f"{path}: no rows")
    return MemberTable(np.array(numbers, dtype=np.int64), np.array(hs), str(path))


def _is_number(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def read_family_member_numbers(path, family: str) -> np.ndarray:
    """Asteroid numbers of one family from an ``asteroid_number,family_name`` CSV.

    This is the layout of ``nesvorny2015_members_karin_veritas_datura_koronis.csv`` (members of
    Karin, Veritas, Datura, ... from the Nesvorny et al. 2015 catalogue). The family name is
    matched case-insensitively.
    """
    path = Path(path)
    with io.StringIO(read_text(path, "an 'asteroid_number,family_name' member list"), newline="") as fh:
        reader = csv.DictReader(fh)
        fields = [f.lower() for f in (reader.fieldnames or [])]
        if "asteroid_number" not in fields or "family_name" not in fields:
            raise ValueError(f"{path}: expected a header 'asteroid_number,family_name', got {reader.fieldnames}")
        key_num = reader.fieldnames[fields.index("asteroid_number")]
        key_fam = reader.fieldnames[fields.index("family_name")]
        by_family: dict[str, list[int]] = {}
        for row in reader:
            by_family.setdefault(row[key_fam].strip(), []).append(int(row[key_num]))
    wanted = {k.lower(): k for k in by_family}
    if family is None or family.lower() not in wanted:
        raise ValueError(f"family {family!r} not in {path.name}; families there: {', '.join(sorted(by_family))}")
    return np.array(sorted(by_family[wanted[family.lower()]]), dtype=np.int64)


def join_magnitudes(numbers, h_table: MemberTable | None, *, what: str = "members",
                    missing: str = "error") -> np.ndarray:
    """Absolute magnitudes of the asteroids ``numbers`` looked up in ``h_table``.

    ``missing="error"`` raises naming how many numbers (and which) have no H; ``"drop"``
    returns the magnitudes of those found only.
    """
    return join_members(numbers, h_table, what=what, missing=missing).h


def join_members(numbers, h_table: MemberTable | None, *, what: str = "members",
                 missing: str = "error") -> MemberTable:
    """The asteroids ``numbers`` with their H from ``h_table`` (as :func:`join_magnitudes`, keeping the numbers)."""
    numbers = np.asarray(numbers, dtype=np.int64)
    if h_table is None:
        raise ValueError(f"{what}: {numbers.size} asteroid numbers but no absolute magnitudes H; "
                         "give an H table (a 'number,H' CSV or a PDS family member table: "
                         "h_table=... in Python, --h-table in the CLI) to turn them into diameters")
    if missing not in ("error", "drop"):
        raise ValueError(f"missing must be 'error' or 'drop', got {missing!r}")
    order = np.argsort(h_table.number, kind="stable")
    sorted_numbers = h_table.number[order]
    pos = np.clip(np.searchsorted(sorted_numbers, numbers), 0, max(sorted_numbers.size - 1, 0))
    found = sorted_numbers[pos] == numbers
    if not np.all(found):
        lost = numbers[~found]
        if missing == "error":
            raise ValueError(f"{what}: {lost.size} of {numbers.size} asteroid numbers have no H in "
                             f"{h_table.source or 'the H table'} (e.g. {', '.join(map(str, lost[:5]))}); "
                             "pass missing='drop' (--missing drop) to use the others")
        if not np.any(found):
            raise ValueError(f"{what}: none of the {numbers.size} asteroid numbers is in "
                             f"{h_table.source or 'the H table'}")
    return MemberTable(numbers[found], h_table.h[order[pos[found]]], h_table.source)


# ---------------------------------------------------------------------------------------------
# observed family SFDs


OBSERVED_FORMATS = ("auto", "sfd", "log", "pds", "h-csv", "members")


def detect_format(path) -> str:
    """Guess the format of an observed-family file from its first data line (see :func:`load_observed`)."""
    path = Path(path)
    first = next(data_lines(path), None)
    if first is None:
        raise ValueError(f"{path}: empty file")
    text = first[1]
    low = text.lower()
    if "asteroid_number" in low and "family" in low:
        return "members"
    if "," in text or ";" in text:
        return "h-csv"
    parts = text.split()
    if len(parts) >= 5 and parts[0].isdigit():
        return "pds"
    if len(parts) == 2 and all(_is_number(p) for p in parts):
        return "sfd"
    raise ValueError(f"{path}: cannot tell the format from its first line {text[:60]!r}; "
                     f"give format= one of {', '.join(OBSERVED_FORMATS[1:])}")


def load_observed(path, *, format: str = "auto", albedo=None, family: str | None = None,
                  h_table=None, missing: str = "error", strict: bool = True) -> CumulativeSFD:
    """An observed family SFD (diameters in m) from a file.

    Formats: ``"sfd"`` a cumulative table D [km], N(>=D) (Boulder ``.hc``, Durda ``.sfd``);
    ``"log"`` the same in log10 (Bottke table); ``"pds"`` a PDS member table (needs
    ``albedo``); ``"h-csv"`` a ``number,H`` table (needs ``albedo``); ``"members"`` an
    ``asteroid_number,family_name`` list (needs ``family``, ``h_table`` — a path or a
    :class:`MemberTable` — and ``albedo``). ``"auto"`` guesses from the first line (a
    two-column table is read as ``"sfd"``; give ``"log"`` explicitly).

    With ``strict`` a cumulative table must already be ordered (D non-increasing, N
    non-decreasing); without it, :func:`fits.read_cumulative_sfd` sorts it.
    """
    got = load_observed_members(path, format=format, albedo=albedo, family=family, h_table=h_table,
                                missing=missing, strict=strict)
    if isinstance(got, CumulativeSFD):
        return got
    sfd = cumulative(got.diameter)
    return CumulativeSFD(sfd.diameter, sfd.number, got.source)


@dataclass(frozen=True)
class ObservedMembers:
    """Observed family members: ``diameter`` [m] and, where the file names them, asteroid ``number``."""

    diameter: np.ndarray
    number: np.ndarray | None
    source: str = ""


def load_observed_members(path, *, format: str = "auto", albedo=None, family: str | None = None,
                          h_table=None, missing: str = "error", strict: bool = True):
    """The members of an observed family as :class:`ObservedMembers` (member tables and lists,
    asteroid numbers kept), or the :class:`CumulativeSFD` of a cumulative table; arguments as
    :func:`load_observed`."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"observed family file {str(path)!r} does not exist")
    fmt = detect_format(path) if format == "auto" else format
    if fmt not in OBSERVED_FORMATS[1:]:
        raise ValueError(f"format must be one of {', '.join(OBSERVED_FORMATS)}, got {format!r}")
    if albedo is not None:  # checked even where the file gives D, not H: a bad value is a mistake
        in_range(albedo, "", "albedo", 1e-3, 1.0)
    if fmt in ("sfd", "log"):
        return read_cumulative_sfd(path, log10=fmt == "log", strict=strict)
    if albedo is None:
        raise ValueError(f"{path.name}: members are given by absolute magnitude H; the geometric albedo "
                         "p_V is needed to convert H to D (albedo=..., --albedo)")
    if fmt == "pds":
        table = read_pds_family_members(path)
    elif fmt == "h-csv":
        table = read_h_table(path)
    else:
        numbers = read_family_member_numbers(path, family)
        if h_table is not None and not isinstance(h_table, MemberTable):
            h_path = Path(h_table)
            h_table = read_pds_family_members(h_path) if detect_format(h_path) == "pds" else read_h_table(h_path)
        table = join_members(numbers, h_table, what=f"{family} members in {path.name}", missing=missing)
    return ObservedMembers(np.atleast_1d(diameter_from_h(table.h, albedo)), table.number, str(path))


def as_observed_sfd(observed) -> CumulativeSFD:
    """``observed`` as a :class:`CumulativeSFD`: a CumulativeSFD, :class:`ObservedMembers`, member
    diameters [m] or a file path."""
    if isinstance(observed, CumulativeSFD):
        return observed
    if isinstance(observed, ObservedMembers):
        sfd = cumulative(observed.diameter)
        return CumulativeSFD(sfd.diameter, sfd.number, observed.source)
    if isinstance(observed, (str, Path)):
        return load_observed(observed)
    arr = np.asarray(to_si(observed, "m", "observed"), dtype=np.float64)
    if arr.size == 0:
        raise ValueError("observed: no family members (empty diameter list)")
    if arr.ndim != 1:
        raise ValueError(f"observed: expected a 1-D array of member diameters [m], got shape {arr.shape}")
    try:
        return cumulative(arr)
    except ValueError as exc:
        raise ValueError(f"observed: {exc}") from None
