"""Case files: TOML read into frozen, validated pydantic models.

A case has a top-level ``kind`` that selects its model (``"couette"``, ``"couette_dem"``,
``"bin"``...). Every model forbids unknown keys and refuses impossible values with a message
that names the key, the value and what is allowed. ``load_case`` accepts a path, a dict or a
case model, and ``overrides`` of the form ``"a.b=value"`` (the CLI's ``--set``), where the
value is read as a TOML value (``0.8``, ``"paper"``, ``true``) or, failing that, a string.

Units are SI except angles, which case files give in degrees under keys ending in ``_deg``.
"""
from __future__ import annotations

import importlib
import json
import math
import tomllib
from pathlib import Path
from typing import Annotated, Any, Literal, Union

from pydantic import BaseModel, ConfigDict, Field, StringConstraints, ValidationError, model_validator

from granflow.closures._registry import available
from granflow.closures.frictional import SchaefferParams, SrivastavaSundaresanParams
from granflow.closures.kinetic import LunParams
from granflow.closures.walls import JohnsonJacksonParams
from granflow.errors import InputError


class Frozen(BaseModel):
    """Base of every case block: immutable, unknown keys refused, every number finite (no inf
    or NaN in any float field), and strict types: a float field takes a float or an int, a bool
    field only true / false, an int field only an int, a string field only a string (nothing
    converted quietly: ``t_end = true`` or ``no_slip = "yes"`` are refused)."""

    model_config = ConfigDict(frozen=True, extra="forbid", allow_inf_nan=False, strict=True)


#: a case ``name``: it goes into file names and the default output folder ``results/<name>``,
#: so letters, digits and ``_ . + -`` only, not starting with ``.`` or ``-`` (no ``/``, no ``..``)
NAME_PATTERN = r"^[A-Za-z0-9_][A-Za-z0-9_.+-]{0,99}$"
CaseName = Annotated[str, StringConstraints(pattern=NAME_PATTERN)]


class Particles(Frozen):
    """The particles: diameter d [m], material density rho_s [kg/m^3], restitution e [-]."""

    d: float = Field(gt=0.0, description="particle diameter [m]")
    rho_s: float = Field(gt=0.0, description="particle material density [kg/m^3]")
    e: float = Field(gt=0.0, le=1.0, description="particle-particle restitution coefficient [-]")


class KineticSpec(Frozen):
    """Kinetic-theory closure block."""

    model: Literal["lun"] = "lun"
    alpha: float = Field(1.6, ge=0.0, description="constant of eq 9 [-]")
    radial: str = "carnahan_starling"

    @model_validator(mode="after")
    def _known_radial(self):
        if self.radial not in available("radial"):
            raise ValueError(f"radial = {self.radial!r}: allowed {', '.join(available('radial'))}")
        return self

    def to_params(self, particles: Particles) -> LunParams:
        return LunParams(d_p=particles.d, rho_s=particles.rho_s, e=particles.e,
                         alpha=self.alpha, radial=self.radial)


class _FrictionBase(Frozen):
    delta_deg: float = Field(28.5, gt=0.0, lt=90.0, description="internal friction angle [deg]")
    eps_max: float = Field(gt=0.0, lt=1.0, description="packing limit [-]")
    mu_f_max: float | None = Field(None, gt=0.0, description="optional cap on mu_f [Pa s]")


class SchaefferSpec(_FrictionBase):
    """S-R-O (Schaeffer) frictional block, eqs 17-18."""

    model: Literal["schaeffer"]
    gdot0: float = Field(0.0, ge=0.0, description="regularisation strain rate [1/s]")

    def to_params(self, particles: Particles) -> SchaefferParams:
        return SchaefferParams(delta=math.radians(self.delta_deg), eps_max=self.eps_max,
                               mu_f_max=self.mu_f_max, gdot0=self.gdot0)


class SrivastavaSundaresanSpec(_FrictionBase):
    """S-S frictional block, eqs 19-21."""

    model: Literal["srivastava_sundaresan"]
    eps_min: float = Field(ge=0.0, lt=1.0, description="friction onset [-]")
    Fr: float = Field(0.05, gt=0.0, description="coefficient of eq 19 [Pa]")
    r: float = Field(2.0, gt=0.0)
    s: float = Field(5.0, gt=0.0)
    n_compaction: float = Field(1.03, gt=1.0)
    pc_form: Literal["paper", "continuous"] = "paper"
    pc_delta: float = Field(0.01, gt=0.0)

    @model_validator(mode="after")
    def _order(self):
        if not self.eps_min < self.eps_max:
            raise ValueError(f"eps_min = {self.eps_min!r}: must be below eps_max = {self.eps_max!r}")
        if self.pc_form == "continuous" and not self.pc_delta < self.eps_max - self.eps_min:
            raise ValueError(f"pc_delta = {self.pc_delta!r}: must be below eps_max - eps_min")
        return self

    def to_params(self, particles: Particles) -> SrivastavaSundaresanParams:
        return SrivastavaSundaresanParams(
            d_p=particles.d, delta=math.radians(self.delta_deg), eps_max=self.eps_max,
            eps_min=self.eps_min, Fr=self.Fr, r=self.r, s=self.s, n_compaction=self.n_compaction,
            pc_form=self.pc_form, pc_delta=self.pc_delta, mu_f_max=self.mu_f_max)


FrictionalSpec = Annotated[Union[SchaefferSpec, SrivastavaSundaresanSpec], Field(discriminator="model")]


class WallSpec(Frozen):
    """Johnson-Jackson wall block (eqs 15-16); ``no_slip`` replaces it by u = 0 at the wall."""

    model: Literal["johnson_jackson"] = "johnson_jackson"
    phi: float = Field(ge=0.0, le=1.0, description="specularity coefficient [-]")
    e_w: float = Field(gt=0.0, le=1.0, description="particle-wall restitution [-]")
    delta_w_deg: float = Field(ge=0.0, lt=90.0, description="wall friction angle [deg]")
    no_slip: bool = False

    def to_params(self, particles: Particles, eps_max: float, radial: str) -> JohnsonJacksonParams:
        return JohnsonJacksonParams(phi=self.phi, e_w=self.e_w, delta_w=math.radians(self.delta_w_deg),
                                    eps_max=eps_max, rho_s=particles.rho_s, radial=radial)


# --------------------------------------------------------------------------- case kinds

_CASE_KINDS: dict[str, type[Frozen]] = {}
#: kinds whose model lives in another module, imported on first use (keeps numba etc. lazy)
_CASE_KIND_MODULES: dict[str, str] = {
    "couette": "granflow.io.case_couette",
    "couette_dem": "granflow.io.case_dem",
    "bin": "granflow.io.case_bin",
}


def register_case_kind(cls: type[Frozen]) -> type[Frozen]:
    """Class decorator: register a case model under the literal value of its ``kind`` field."""
    kind_field = cls.model_fields.get("kind")
    if kind_field is None or getattr(kind_field.annotation, "__args__", None) is None:
        raise TypeError(f"{cls.__name__} needs a field kind: Literal['...']")
    (kind,) = kind_field.annotation.__args__
    _CASE_KINDS[kind] = cls
    return cls


def case_kinds() -> tuple[str, ...]:
    """Every case kind that can be loaded."""
    return tuple(sorted(set(_CASE_KINDS) | set(_CASE_KIND_MODULES)))


def case_model(kind: str) -> type[Frozen]:
    """The model class of case ``kind``."""
    if kind not in _CASE_KINDS and kind in _CASE_KIND_MODULES:
        try:
            importlib.import_module(_CASE_KIND_MODULES[kind])
        except ModuleNotFoundError as exc:  # a kind announced but not built in this version
            raise InputError(f"kind = {kind!r}: this case kind is not available ({exc.name} is missing)") from None
    if kind not in _CASE_KINDS:
        raise InputError(f"kind = {kind!r}: unknown case kind; allowed: {', '.join(case_kinds())}")
    return _CASE_KINDS[kind]


def _parse_value(text: str) -> Any:
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        return text


def apply_overrides(data: dict, overrides: list[str] | tuple[str, ...]) -> dict:
    """Return a copy of ``data`` with each ``"a.b.c=value"`` set (the CLI's ``--set``)."""
    data = json.loads(json.dumps(data))  # deep copy of plain TOML data
    for item in overrides:
        if "=" not in item:
            raise InputError(f"--set {item!r}: expected key=value, e.g. frictional.eps_max=0.64")
        key, value = item.split("=", 1)
        parts = [p for p in key.strip().split(".") if p]
        if not parts:
            raise InputError(f"--set {item!r}: empty key")
        node = data
        for part in parts[:-1]:
            child = node.setdefault(part, {})
            if not isinstance(child, dict):
                raise InputError(f"--set {item!r}: {part!r} is a value, not a table")
            node = child
        node[parts[-1]] = _parse_value(value.strip())
    return data


#: clearer words for pydantic's messages on the strict, finite types of ``Frozen``
_FRIENDLY = {
    "finite_number": "must be a finite number (inf and nan are not allowed)",
    "float_type": "must be a number (a float or an integer; true/false and strings are not numbers)",
    "int_type": "must be an integer",
    "bool_type": "must be true or false",
    "string_type": "must be a string",
    "string_pattern_mismatch": "must be letters, digits and _ . + - only, not starting with . or - (it names "
                               "files and the output folder)",
}


def format_validation_error(exc: ValidationError, prefix: str = "", names: dict | None = None) -> str:
    """One line per problem: ``field a.b: value X: what is allowed``, joined by '; '.

    ``names`` maps a field's dotted location to the name the user typed (e.g. a CLI flag).
    """
    parts = []
    tags = set(available("frictional"))  # a tagged union puts the tag into the location: drop it
    for err in exc.errors():
        loc = ".".join(str(p) for i, p in enumerate(err["loc"])
                       if not (i > 0 and err["loc"][i - 1] == "frictional" and p in tags))
        loc = (names or {}).get(loc, loc)
        msg = err["msg"].removeprefix("Value error, ")
        if err["type"] == "extra_forbidden":
            parts.append(f"{prefix}{loc}: unknown key (value {err['input']!r})")
        elif err["type"] == "missing":
            parts.append(f"{prefix}{loc}: required key is missing")
        else:
            where = f"{prefix}{loc}: " if loc else prefix
            msg = _FRIENDLY.get(err["type"], msg)
            value = str(err["input"]).lower() if isinstance(err["input"], bool) else repr(err["input"])
            parts.append(f"{where}value {value}: {msg}" if not isinstance(err["input"], dict)
                         else f"{where}{msg}")
    return "; ".join(parts)


def read_toml(path: str | Path) -> dict:
    """Read a TOML file; a missing or malformed file is an InputError."""
    path = Path(path)
    try:
        with path.open("rb") as fh:
            return tomllib.load(fh)
    except FileNotFoundError:
        raise InputError(f"case file {str(path)!r}: no such file") from None
    except IsADirectoryError:
        raise InputError(f"case file {str(path)!r}: is a directory, expected a TOML file") from None
    except OSError as exc:  # no permission, an I/O error...
        raise InputError(f"case file {str(path)!r}: cannot be read ({exc.strerror or exc})") from None
    except UnicodeDecodeError as exc:
        raise InputError(f"case file {str(path)!r}: not a text file (byte {exc.start} is not UTF-8); "
                         "expected a TOML file") from None
    except tomllib.TOMLDecodeError as exc:
        raise InputError(f"case file {str(path)!r}: not valid TOML ({exc})") from None


def load_case(source, overrides: list[str] | tuple[str, ...] = ()):
    """Validate a case given as a TOML path, a dict, or an already built case model.

    Raises
    ------
    InputError
        With one line naming every bad key, its value and what is allowed.
    """
    if isinstance(source, Frozen) and not overrides:
        return source
    if isinstance(source, Frozen):
        data = source.model_dump(mode="json")
    elif isinstance(source, dict):
        data = source
    else:
        data = read_toml(source)
    data = apply_overrides(data, overrides)
    kind = data.get("kind")
    if kind is None:
        raise InputError(f"kind: required key is missing; allowed: {', '.join(case_kinds())}")
    if not isinstance(kind, str):
        raise InputError(f"kind: value {kind!r}: must be a string; allowed: {', '.join(case_kinds())}")
    model = case_model(kind)
    try:
        return model.model_validate(data)
    except ValidationError as exc:
        raise InputError(format_validation_error(exc)) from None


def case_warnings(case: Frozen) -> list[str]:
    """One line each where a valid case leaves the range its model is meant for (e.g. a bin
    orifice under about 5 particle diameters); empty for most cases."""
    warn = getattr(case, "range_warnings", None)
    return list(warn()) if callable(warn) else []


def case_json(case: Frozen) -> str:
    """The resolved case (defaults filled) as a JSON string, for output attributes."""
    return json.dumps(case.model_dump(mode="json"), sort_keys=True)
