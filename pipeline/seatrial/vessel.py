"""Vessel particulars (``vessel.toml``) and trial sidecars (``<trial_id>.toml``).

The keys are a public interface (docs/conventions.md §3, docs/configuration.md). They are
declared once, in the key tables :data:`VESSEL_KEYS`, :data:`VESSEL_TABLES` and
:data:`SIDECAR_KEYS` (name, type, unit, default, range, stage that reads it); the
parsers validate against these tables and :func:`vessel_json_schema` /
:func:`sidecar_json_schema` generate ``schemas/vessel.schema.json`` and
``schemas/sidecar.schema.json`` from them (``python -m seatrial.vessel schemas``
rewrites the committed files; tests/stages/test_vessel_config.py checks they are current).

Parsing raises :class:`~seatrial.common.errors.VesselConfigError` naming the file and the
key: a missing required key, a wrong type, a value outside its range, and an
unknown key (with the closest known key, ``difflib.get_close_matches``): a typo
such as ``wake_fracton`` is never kept while the real key is estimated.

Sidecar angle ranges (``rudder_deg``, ``trigger_deg``: 1..45 deg). Sea trials use
the 10/10 and 20/20 zigzags of IMO MSC.137(76) §4.2.6 and ITTC 7.5-04-02-01 (2017)
§2.2.2 ("common values are 10/10 and 20/20; other combinations can be applied");
free-running model tests add small and large ones (5/5, 10/5, 20/5, 35/5, and 5/1
for course-keeping studies). The steering gear must reach 35 deg each side
(SOLAS II-1 Reg. 29.3.2, the turning-circle angle of MSC.137(76) §4.2.2);
high-lift rudders go to about 45 deg. An angle below 1 deg cannot be told from
rudder-indicator noise and quantisation (0.1 deg) and sea-state yaw, so 1..45 deg
covers every practice and rejects 0, negative angles and unit mistakes such as 1000.
"""

from __future__ import annotations

import dataclasses
import datetime as _dt
import difflib
import json
import math
import re
import sys
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from seatrial.common.errors import VesselConfigError
from seatrial.physics.units import KNOT

__all__ = ["ANGLE_RANGE_DEG", "Autopilot", "DATE_PATTERN", "DEPENDENT_REQUIRED", "DOC_BEGIN", "DOC_END", "Derivatives",
           "FORMAT_NAME_PATTERN", "HULL_FORMS", "Key", "RUDDER_SIGNS", "Resistance", "SCHEMA_FILES", "SIDECAR_KEYS",
           "SIDE_ALIASES", "TRIAL_KINDS", "TrialMeta", "VESSEL_KEYS", "VESSEL_TABLES", "Vessel",
           "configuration_tables_markdown", "load_sidecar", "load_vessel", "parse_sidecar", "parse_vessel",
           "schema_text", "sidecar_json_schema", "vessel_json_schema", "write_configuration_doc", "write_schemas"]

HULL_FORMS = ("cargo", "tanker", "container", "ferry", "bulker", "roro", "naval", "other")
RUDDER_SIGNS = ("starboard", "port")
TRIAL_KINDS = ("zigzag", "course_keeping", "turning", "other")
#: accepted spellings of the sidecar's first_side, normalised to "starboard" / "port"
SIDE_ALIASES = {"starboard": ("starboard", "stbd", "sb", "+1", "1"), "port": ("port", "ps", "-1")}
#: a sidecar ``format`` is a plain file name in schemas/formats (no path, no dots)
FORMAT_NAME_PATTERN = r"^[a-z0-9_]+$"
#: a sidecar ``date``: ISO 8601 date, optionally followed by a time
DATE_PATTERN = r"^\d{4}-\d{2}-\d{2}([T ].*)?$"
#: nominal sidecar angles [deg] (module docstring for the sources)
ANGLE_RANGE_DEG = (1.0, 45.0)


# --------------------------------------------------------------------------- the key tables
@dataclass(frozen=True)
class Key:
    """One configuration key: the single source of the parser, the JSON Schema and the docs."""

    name: str
    type: str                      # "string" | "number"
    unit: str = "-"
    doc: str = ""
    stage: str = ""                # which stage reads it
    required: bool = False
    default: Any = None            # value used when absent (None: absent / estimated, see doc)
    range: tuple[float, float] | None = None  # inclusive (min, max)
    enum: tuple | None = None
    pattern: str | None = None     # regular expression a string must match (re.fullmatch)
    pattern_doc: str = ""          # what the pattern means, for the error message
    min_length: int = 1            # strings: 0 for free text that may be empty


_GEOM = "vessel (stored in `vessels`), criterion"
VESSEL_KEYS: tuple[Key, ...] = (
    Key("id", "string", doc="vessel id; equals the folder name", stage="driver (vessel_id)", required=True),
    Key("name", "string", doc="vessel name", stage="vessel (stored in `vessels`)", required=True),
    Key("hull_form", "string", doc="hull form, for the fleet comparisons", stage="queries, views",
        required=True, enum=HULL_FORMS),
    Key("lpp_m", "number", "m", "length between perpendiculars L", "identify (K' = K L/U, T' = T U/L), "
        "detect (IMO L/V), criterion, gaps", required=True, range=(1.0, 500.0)),
    Key("beam_m", "number", "m", "moulded beam B", "criterion (mass, added mass, wetted surface)",
        required=True, range=(0.2, 90.0)),
    Key("draught_m", "number", "m", "mean draught d", "criterion", required=True, range=(0.05, 35.0)),
    Key("block_coefficient", "number", "-", "block coefficient C_B", "criterion", required=True,
        range=(0.3, 0.95)),
    Key("speed_kn", "number", "kn", "nominal approach speed of the trials: the IMO L/V, and K', T' of a "
        "trial only when its measured approach speed is missing (flagged; docs/conventions.md §5)",
        "detect (IMO L/V), identify, criterion, gaps (fallback U)", required=True, range=(0.5, 45.0)),
    Key("rudder_area_m2", "number", "m^2", "movable rudder area A_R", "criterion (R'dd)", required=True,
        range=(0.001, 500.0)),
    Key("rudder_aspect_ratio", "number", "-", "rudder aspect ratio Lambda (Fujii's f_alpha); estimated "
        "1.8 when absent", "criterion", range=(0.2, 6.0)),
    Key("propeller_diameter_m", "number", "m", "propeller diameter D; estimated 0.65 d when absent",
        "criterion (propeller loading)", range=(0.05, 15.0)),
    Key("wake_fraction", "number", "-", "effective wake fraction w at the propeller; estimated "
        "0.5 C_B - 0.05 (Harvald) when absent", "criterion", range=(0.0, 0.7)),
    Key("thrust_deduction", "number", "-", "thrust deduction t; estimated 0.6 w when absent", "criterion",
        range=(0.0, 0.6)),
    Key("rudder_sign", "string", doc="which way a positive logged rudder turns the bow",
        stage="ingest (sign of the rudder column)", default="starboard", enum=RUDDER_SIGNS),
    Key("rudder_epsilon", "number", "-", "Hasegawa's rudder inflow factor eps (Table 1); interpolated "
        "in C_B over Table 1 when absent", "criterion (R'dd)", range=(0.3, 3.0)),
    Key("rudder_kappa", "number", "-", "Hasegawa's kappa (Table 1); 0.675 (model A) when absent",
        "criterion (R'dd)", range=(0.0, 2.0)),
    Key("propeller_kt_over_j2", "number", "-", "propeller loading K_T/J^2; from thrust = R0/(1-t) when "
        "absent", "criterion (R'dd)", range=(0.0, 20.0)),
    Key("scale_ratio", "number", "-", "lambda = ship length / model length, for free-running model tests "
        "whose particulars (lpp_m, speed_kn, ...) are the model's; the IMO verdict uses the full-scale "
        "L/V = model L/V * sqrt(lambda) (Froude scaling), K and T are also reported at full scale "
        "(K / sqrt(lambda), T sqrt(lambda)); 1 for a ship", "detect (IMO L/V), identify, gaps (full-scale K, T)",
        default=1.0, range=(1.0, 200.0)),
    # windage (issue #22): the wind candidate of the model-gap workflow (seatrial.physics.wind)
    Key("windage_lateral_m2", "number", "m^2", "lateral projected windage area A_L of hull and superstructure "
        "(at the particulars' scale); estimated 0.0413 L^2 (KVLCC2 proportions) when absent, marked estimated",
        "gaps (the wind candidate's predicted gain)", range=(0.001, 1.0e5)),
    Key("windage_frontal_m2", "number", "m^2", "frontal projected windage area A_F; estimated 0.121 L B "
        "(KVLCC2 proportions) when absent, marked estimated", "gaps (Blendermann's coefficients)",
        range=(0.001, 2.0e4)),
    Key("windage_centroid_m", "number", "m", "horizontal distance of A_L's centroid forward of midship (aft "
        "negative); 0 when absent", "gaps (Blendermann's yaw moment)", range=(-250.0, 250.0)),
)

VESSEL_TABLES: dict[str, tuple[Key, ...]] = {
    "resistance": (
        Key("model_r_uu", "number", "-", "model-test R'uu = R0 / (0.5 rho L^2 V^2); needs model_lpp_m",
            "criterion (R'uu scaled with ITTC-1957)", range=(0.0, 0.1)),
        Key("model_lpp_m", "number", "m", "length of the model R'uu was measured on", "criterion",
            range=(0.1, 50.0)),
        Key("ct_full_scale", "number", "-", "full-scale total resistance coefficient C_T (instead of "
            "model_r_uu)", "criterion", range=(0.0, 0.02)),
        Key("wetted_surface_m2", "number", "m^2", "full-scale wetted surface S; Mumford's formula when "
            "absent", "criterion", range=(0.1, 50000.0)),
    ),
    "derivatives": (
        Key("m_y", "number", "-", "added mass -Y'vdot (Hasegawa Table 1, / 0.5 rho L^3); Clarke's "
            "formula when absent", "criterion (R'rr)", range=(0.0, 0.1)),
        Key("x_vr", "number", "-", "X'vr; (X'vr - Y'vdot)/(-Y'vdot) = C_B when absent", "criterion",
            range=(-0.1, 0.1)),
        Key("x_vv", "number", "-", "X'vv; 0 when absent", "criterion", range=(-0.1, 0.1)),
        Key("x_rr", "number", "-", "X'rr; 0 when absent", "criterion", range=(-0.1, 0.1)),
    ),
    "autopilot": (
        Key("kp", "number", "deg/deg", "PD autopilot proportional gain; fleet default 1.5 when absent",
            "criterion (predicted J)", range=(0.0, 20.0)),
        Key("kd", "number", "s", "PD autopilot derivative gain; from damping ratio 0.8 when absent",
            "criterion (predicted J)", range=(0.0, 2000.0)),
    ),
}

SIDECAR_KEYS: tuple[Key, ...] = (
    Key("kind", "string", doc="trial kind; inferred from the data when absent (the data wins when they "
        "disagree: detect); `turning`: a turning circle (seatrial.turning)", stage="detect", enum=TRIAL_KINDS),
    Key("rudder_deg", "number", "deg", "nominal rudder angle (10 of a 10/10); inferred from the rudder "
        "plateaus when absent; the data wins when they disagree", "detect (IMO verdict)",
        range=ANGLE_RANGE_DEG),
    Key("trigger_deg", "number", "deg", "nominal heading trigger (the second 10 of a 10/10); inferred "
        "from the deviations at the executes when absent; the data wins when they disagree",
        "detect (trigger crossings, IMO verdict)", range=ANGLE_RANGE_DEG),
    Key("format", "string", doc="name of a format file schemas/formats/NAME.toml for a foreign export",
        stage="ingest", pattern=FORMAT_NAME_PATTERN,
        pattern_doc="a plain format name: the file schemas/formats/NAME.toml, without path or extension"),
    Key("date", "string", doc="trial date, ISO 8601 (YYYY-MM-DD, a TOML date or a string); completes "
        "time-of-day-only exports", stage="ingest, trials.trial_date", pattern=DATE_PATTERN,
        pattern_doc="an ISO 8601 date YYYY-MM-DD"),
    Key("loading", "string", doc="loading condition (free text)", stage="trials.loading (report, kt_trend)",
        min_length=0),
    Key("notes", "string", doc="free text", stage="trials.notes", min_length=0),
    Key("first_side", "string", doc="first rudder to starboard or port; the rudder record wins when they "
        "disagree", stage="detect", enum=tuple(a for names in SIDE_ALIASES.values() for a in names)),
)

#: keys of a table that need another key of the same table (JSON Schema ``dependentRequired``)
DEPENDENT_REQUIRED: dict[str, dict[str, list[str]]] = {
    "resistance": {"model_r_uu": ["model_lpp_m"]},  # R'uu is scaled from the model's length
}

#: keys the design mentions but no stage reads yet: rejected with this hint
_NOT_SUPPORTED: dict[str, str] = {}


# --------------------------------------------------------------------------- data classes
@dataclass(frozen=True)
class Resistance:
    """Resistance data for Hasegawa's R'uu (docs/conventions.md §7); all optional."""

    model_r_uu: float | None = None  # R'uu = R0 / (0.5 rho L^2 V^2) on the model [-]
    model_lpp_m: float | None = None  # model length [m]
    ct_full_scale: float | None = None  # full-scale total resistance coefficient C_T [-]
    wetted_surface_m2: float | None = None  # full-scale wetted surface S [m^2]


@dataclass(frozen=True)
class Derivatives:
    """Non-dimensional hydrodynamic derivatives as in Hasegawa (1980) Table 1."""

    m_y: float | None = None  # added mass -Y'vdot [-]
    x_vr: float | None = None  # X'vr [-]
    x_vv: float | None = None  # X'vv [-]
    x_rr: float | None = None  # X'rr [-]


@dataclass(frozen=True)
class Autopilot:
    """PD autopilot delta = -kp (psi - psi_ref) - kd r (deg/deg, deg/(deg/s))."""

    kp: float | None = None  # [deg/deg]
    kd: float | None = None  # [s]


_TABLE_CLASSES = {"resistance": Resistance, "derivatives": Derivatives, "autopilot": Autopilot}


@dataclass(frozen=True)
class Vessel:
    id: str
    name: str
    hull_form: str
    lpp_m: float
    beam_m: float
    draught_m: float
    block_coefficient: float
    speed_kn: float
    rudder_area_m2: float
    rudder_aspect_ratio: float | None = None
    propeller_diameter_m: float | None = None
    wake_fraction: float | None = None
    thrust_deduction: float | None = None
    rudder_sign: str = "starboard"
    rudder_epsilon: float | None = None  # Hasegawa's eps [-]
    rudder_kappa: float | None = None  # Hasegawa's kappa [-]
    propeller_kt_over_j2: float | None = None  # K_T / J^2 [-]
    scale_ratio: float = 1.0  # lambda = ship length / model length [-]
    windage_lateral_m2: float | None = None  # A_L [m^2] (None: estimated, seatrial.physics.wind)
    windage_frontal_m2: float | None = None  # A_F [m^2]
    windage_centroid_m: float | None = None  # s_L [m], + forward of midship
    resistance: Resistance = field(default_factory=Resistance)
    derivatives: Derivatives = field(default_factory=Derivatives)
    autopilot: Autopilot = field(default_factory=Autopilot)

    @property
    def speed_mps(self) -> float:
        """Approach speed U [m/s]."""
        return self.speed_kn * KNOT

    @property
    def l_over_v_s(self) -> float:
        """Full-scale L/V [s], used by the IMO limits (MSC.137(76) §5.3.3).

        For a model test (``scale_ratio`` lambda > 1) the particulars are the model's; Froude
        scaling (V ~ sqrt(L)) gives L/V at full scale = model L/V * sqrt(lambda)."""
        return self.lpp_m / self.speed_mps * math.sqrt(self.scale_ratio)

    @classmethod
    def from_row(cls, r: dict) -> "Vessel":
        """The vessel rebuilt from its ``vessels`` row (the inverse of :meth:`to_row`)."""
        pick = lambda prefix, sub: sub(**{f: r.get(prefix + f) for f in sub.__dataclass_fields__})  # noqa: E731
        return cls(id=r["vessel_id"], name=r["name"], hull_form=r["hull_form"], lpp_m=r["lpp_m"],
                   beam_m=r["beam_m"], draught_m=r["draught_m"], block_coefficient=r["block_coefficient"],
                   speed_kn=r["speed_kn"], rudder_area_m2=r["rudder_area_m2"],
                   rudder_aspect_ratio=r["rudder_aspect_ratio"], propeller_diameter_m=r["propeller_diameter_m"],
                   wake_fraction=r["wake_fraction"], thrust_deduction=r["thrust_deduction"],
                   rudder_sign=r["rudder_sign"], scale_ratio=r.get("scale_ratio") or 1.0,
                   windage_lateral_m2=r.get("windage_lateral_m2"), windage_frontal_m2=r.get("windage_frontal_m2"),
                   windage_centroid_m=r.get("windage_centroid_m"),
                   resistance=pick("resistance_", Resistance),
                   derivatives=pick("derivative_", Derivatives), autopilot=pick("autopilot_", Autopilot))

    def to_row(self) -> dict[str, Any]:
        """Flat row for the ``vessels`` table."""
        row = {k: getattr(self, k) for k in (
            "id", "name", "hull_form", "lpp_m", "beam_m", "draught_m", "block_coefficient",
            "speed_kn", "rudder_area_m2", "rudder_aspect_ratio", "propeller_diameter_m",
            "wake_fraction", "thrust_deduction", "rudder_sign", "scale_ratio",
            "windage_lateral_m2", "windage_frontal_m2", "windage_centroid_m")}
        row["vessel_id"] = row.pop("id")
        for prefix, obj in (("resistance_", self.resistance), ("derivative_", self.derivatives),
                            ("autopilot_", self.autopilot)):
            for f in dataclasses.fields(obj):
                row[prefix + f.name] = getattr(obj, f.name)
        return row


@dataclass(frozen=True)
class TrialMeta:
    """Optional sidecar ``<trial_id>.toml``; every field may be absent (inferred later)."""

    kind: str | None = None
    rudder_deg: float | None = None
    trigger_deg: float | None = None
    format: str | None = None
    date: str | None = None
    loading: str | None = None
    notes: str | None = None
    first_side: str | None = None  # "starboard" | "port"

    def __post_init__(self):
        # the format name becomes a file name: never a path (also for metas built in code)
        if self.format is not None and not re.fullmatch(FORMAT_NAME_PATTERN, str(self.format)):
            raise VesselConfigError(f"'{self.format}' is not a plain format name ({FORMAT_NAME_PATTERN}: the "
                                    f"file schemas/formats/NAME.toml, without path or extension)", key="format")


# --------------------------------------------------------------------------- validation
def _unknown_key_error(unknown: list[str], known: list[str], path: str, prefix: str = "",
                       elsewhere: dict[str, str] | None = None) -> VesselConfigError:
    """``unknown key 'x' (did you mean 'y'?)`` for each unknown key (dotted for sub-tables)."""
    parts = []
    for k in unknown:
        name = prefix + k
        hint = ""
        if k in _NOT_SUPPORTED and not prefix:
            hint = f" ({_NOT_SUPPORTED[k]})"
        else:
            lower = {n.lower(): n for n in known}
            close = ([lower[k.lower()]] if k.lower() in lower else
                     [lower[c] for c in difflib.get_close_matches(k.lower(), list(lower), n=1, cutoff=0.6)])
            if close:
                hint = f" (did you mean '{prefix}{close[0]}'?)"
            elif elsewhere and k in elsewhere:
                hint = f" (it belongs in the [{elsewhere[k]}] table)"
        parts.append(f"'{name}'{hint}")
    word = "unknown key" if len(parts) == 1 else "unknown keys"
    return VesselConfigError(f"{word} {', '.join(parts)}", path=path, key=prefix + unknown[0],
                             key_in_message=False)


def _number(value: Any, key: Key, path: str, name: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise VesselConfigError(f"must be a number, got {value!r}", path=path, key=name)
    value = float(value)
    if not math.isfinite(value):
        raise VesselConfigError(f"must be finite, got {value!r}", path=path, key=name)
    if key.range and not (key.range[0] <= value <= key.range[1]):
        unit = f" {key.unit}" if key.unit not in ("-", "") else ""
        raise VesselConfigError(f"{value:g} is outside the plausible range {key.range[0]:g}..{key.range[1]:g}"
                                f"{unit}", path=path, key=name)
    return value


def _string(value: Any, key: Key, path: str, name: str) -> str:
    if key.name == "date" and isinstance(value, (_dt.date, _dt.datetime)):
        value = value.isoformat()
    if not isinstance(value, str) or len(value.strip()) < key.min_length:
        what = "a non-empty string" if key.min_length else "a string"
        raise VesselConfigError(f"must be {what}, got {value!r}", path=path, key=name)
    value = value.strip()
    if key.pattern and not re.fullmatch(key.pattern, value):
        raise VesselConfigError(f"'{value}' is not {key.pattern_doc or 'valid'} ({key.pattern})",
                                path=path, key=name)
    if key.name == "date":
        try:
            _dt.date.fromisoformat(value[:10])
        except ValueError:
            raise VesselConfigError(f"'{value}' is not a valid date (YYYY-MM-DD)", path=path, key=name) from None
    return value


def _validate(data: dict, keys: tuple[Key, ...], path: str, prefix: str = "",
              tables: dict[str, tuple[Key, ...]] | None = None) -> dict[str, Any]:
    """Check ``data`` against a key table; return the converted values (absent keys left out)."""
    tables = tables or {}
    by_name = {k.name: k for k in keys}
    allowed = list(by_name) + list(tables)
    unknown = sorted(k for k in data if k not in by_name and k not in tables)
    if unknown:
        elsewhere = {k.name: t for t, ks in tables.items() for k in ks}
        raise _unknown_key_error(unknown, allowed, path, prefix, elsewhere)
    out: dict[str, Any] = {}
    for key in keys:
        name = prefix + key.name
        if key.name not in data:
            if key.required:
                raise VesselConfigError("is required but missing", path=path, key=name)
            continue
        value = data[key.name]
        if key.type == "number":
            out[key.name] = _number(value, key, path, name)
        else:
            if key.name == "first_side" and isinstance(value, int) and not isinstance(value, bool):
                value = str(value)
            out[key.name] = _string(value, key, path, name)
            if key.enum is not None:
                v = out[key.name].lower() if key.name == "first_side" else out[key.name]
                if v not in key.enum:
                    raise VesselConfigError(f"'{out[key.name]}' is not one of {key.enum}", path=path, key=name)
                out[key.name] = v
    for tname, tkeys in tables.items():
        if tname not in data:
            continue
        if not isinstance(data[tname], dict):
            raise VesselConfigError("must be a table", path=path, key=tname)
        out[tname] = _validate(data[tname], tkeys, path, prefix=f"{tname}.")
    return out


def parse_vessel(data: dict, path: str = "vessel.toml", folder_name: str | None = None) -> Vessel:
    """Validate a parsed vessel.toml mapping; raise VesselConfigError naming the file and the key."""
    values = _validate(data, VESSEL_KEYS, path, tables=VESSEL_TABLES)
    if folder_name is not None and values["id"] != folder_name:
        raise VesselConfigError(f"'{values['id']}' must equal the folder name '{folder_name}'",
                                path=path, key="id")
    for tname, deps in DEPENDENT_REQUIRED.items():
        table = values.get(tname, {})
        for key, needed in deps.items():
            for other in needed:
                if key in table and other not in table:
                    raise VesselConfigError(f"is needed with {tname}.{key}", path=path, key=f"{tname}.{other}")
    for tname, cls in _TABLE_CLASSES.items():
        values[tname] = cls(**values.get(tname, {}))
    return Vessel(**values)


def load_vessel(path: Path) -> Vessel:
    """Read and validate ``path`` (a vessel.toml)."""
    path = Path(path)
    if not path.is_file():
        raise VesselConfigError("vessel.toml is missing (every vessel folder needs one)", path=str(path))
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8-sig"))  # a UTF-8 BOM is accepted
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise VesselConfigError(f"not valid TOML: {exc}", path=str(path)) from None
    return parse_vessel(data, str(path), folder_name=path.parent.name)


def parse_sidecar(data: dict, path: str = "sidecar.toml") -> TrialMeta:
    """Validate a parsed sidecar mapping (keys and ranges of :data:`SIDECAR_KEYS`)."""
    values = _validate(data, SIDECAR_KEYS, path)
    if "first_side" in values:
        values["first_side"] = next(side for side, names in SIDE_ALIASES.items()
                                    if values["first_side"] in names)
    return TrialMeta(**values)


def load_sidecar(path: Path) -> TrialMeta:
    """Read an optional trial sidecar; a missing file gives an empty TrialMeta."""
    path = Path(path)
    if not path.is_file():
        return TrialMeta()
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8-sig"))  # a UTF-8 BOM is accepted
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise VesselConfigError(f"not valid TOML: {exc}", path=str(path)) from None
    return parse_sidecar(data, str(path))


# --------------------------------------------------------------------------- JSON Schema
_SCHEMA_DIALECT = "https://json-schema.org/draft/2020-12/schema"


def _key_schema(key: Key) -> dict[str, Any]:
    desc = key.doc + (f" [{key.unit}]" if key.unit not in ("-", "") else "") + \
        (f". Read by: {key.stage}" if key.stage else "")
    s: dict[str, Any] = {"type": key.type, "description": desc}
    if key.name == "first_side":  # a TOML integer +1 / -1 is accepted too
        assert key.enum is not None  # KEYS lists the side names of first_side
        s = {"type": ["string", "integer"], "description": desc, "enum": [*key.enum, 1, -1]}
    elif key.enum is not None:
        s["enum"] = list(key.enum)
    if key.type == "string" and key.enum is None and key.min_length:
        s["minLength"] = key.min_length
    if key.pattern:
        s["pattern"] = key.pattern
    if key.range:
        s["minimum"], s["maximum"] = key.range
    if key.default is not None:
        s["default"] = key.default
    return s


def _object_schema(keys: tuple[Key, ...]) -> dict[str, Any]:
    out: dict[str, Any] = {"type": "object", "additionalProperties": False,
                           "properties": {k.name: _key_schema(k) for k in keys}}
    req = [k.name for k in keys if k.required]
    if req:
        out["required"] = req
    return out


def vessel_json_schema() -> dict[str, Any]:
    """JSON Schema (2020-12) of vessel.toml, generated from :data:`VESSEL_KEYS` / :data:`VESSEL_TABLES`."""
    s = {"$schema": _SCHEMA_DIALECT, "$id": "seatrial/schemas/vessel.schema.json",
         "title": "seatrial vessel.toml",
         "description": "Particulars of one vessel: ARCHIVE/<vessel_id>/vessel.toml (docs/configuration.md). "
                        "Generated by seatrial.vessel.vessel_json_schema(); do not edit by hand.",
         **_object_schema(VESSEL_KEYS)}
    for tname, tkeys in VESSEL_TABLES.items():
        s["properties"][tname] = {"description": f"optional [{tname}] table", **_object_schema(tkeys)}
        if tname in DEPENDENT_REQUIRED:
            s["properties"][tname]["dependentRequired"] = DEPENDENT_REQUIRED[tname]
    s["properties"]["id"]["description"] += " (the loader also checks it equals the folder name)"
    return s


def sidecar_json_schema() -> dict[str, Any]:
    """JSON Schema (2020-12) of a trial sidecar, generated from :data:`SIDECAR_KEYS`."""
    return {"$schema": _SCHEMA_DIALECT, "$id": "seatrial/schemas/sidecar.schema.json",
            "title": "seatrial trial sidecar <trial_id>.toml",
            "description": "Optional metadata of one trial log, beside it (docs/configuration.md). "
                           "Generated by seatrial.vessel.sidecar_json_schema(); do not edit by hand.",
            **_object_schema(SIDECAR_KEYS)}


# --------------------------------------------------------------------------- docs tables
DOC_BEGIN = "<!-- generated by seatrial.vessel.configuration_tables_markdown(); do not edit by hand -->"
DOC_END = "<!-- end of generated tables -->"


def _md_row(key: Key, prefix: str = "") -> str:
    if key.enum is not None:
        rng = " \\| ".join(f"`{v}`" for v in key.enum)
    elif key.range is not None:
        rng = f"{key.range[0]:g} .. {key.range[1]:g}"
    elif key.pattern is not None:
        rng = f"`{key.pattern}`"
    else:
        rng = "non-empty" if key.min_length else "any"
    default = "**required**" if key.required else (f"`{key.default}`" if key.default is not None else "absent")
    cells = [f"`{prefix}{key.name}`", key.type, key.unit, default, rng, key.stage, key.doc]
    return "| " + " | ".join(c.replace("|", "\\|") if c is not rng else c for c in cells) + " |"


def configuration_tables_markdown() -> str:
    """The key tables of docs/configuration.md, generated from the parser's tables."""
    head = ("| key | type | unit | default | range | read by | meaning |\n"
            "| --- | --- | --- | --- | --- | --- | --- |")
    parts = ["### vessel.toml (top level)", "", head, *(_md_row(k) for k in VESSEL_KEYS)]
    for tname, tkeys in VESSEL_TABLES.items():
        parts += ["", f"### vessel.toml `[{tname}]` (optional table)", "", head,
                  *(_md_row(k, f"{tname}.") for k in tkeys)]
    parts += ["", "### Trial sidecar `<trial_id>.toml` (optional file, every key optional)", "", head,
              *(_md_row(k) for k in SIDECAR_KEYS)]
    return "\n".join(parts) + "\n"


def write_configuration_doc(path: Path) -> None:
    """Replace the generated section of docs/configuration.md (between DOC_BEGIN and DOC_END)."""
    text = Path(path).read_text(encoding="utf-8")
    a, b = text.index(DOC_BEGIN) + len(DOC_BEGIN), text.index(DOC_END)
    Path(path).write_text(text[:a] + "\n" + configuration_tables_markdown() + text[b:], encoding="utf-8")


SCHEMA_FILES = {"vessel.schema.json": vessel_json_schema, "sidecar.schema.json": sidecar_json_schema}


def schema_text(name: str) -> str:
    """The committed text of schemas/``name`` (sorted keys would lose the table order: kept as built)."""
    return json.dumps(SCHEMA_FILES[name](), indent=2, ensure_ascii=False) + "\n"


def write_schemas(schemas_dir: Path) -> list[Path]:
    """(Re)write the JSON Schemas into ``schemas_dir``."""
    out = []
    for name in SCHEMA_FILES:
        p = Path(schemas_dir) / name
        p.write_text(schema_text(name), encoding="utf-8")
        out.append(p)
    return out


if __name__ == "__main__":  # python -m seatrial.vessel schemas [DIR] | docs FILE
    if len(sys.argv) >= 2 and sys.argv[1] == "schemas":
        from seatrial.common.resources import SCHEMAS_DIR

        for p in write_schemas(Path(sys.argv[2]) if len(sys.argv) > 2 else SCHEMAS_DIR):
            print(p)
    elif len(sys.argv) == 3 and sys.argv[1] == "docs":
        write_configuration_doc(Path(sys.argv[2]))
        print(sys.argv[2])
    else:
        print("usage: python -m seatrial.vessel schemas [DIR] | docs docs/configuration.md", file=sys.stderr)
        sys.exit(2)
