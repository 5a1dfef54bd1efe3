"""``Config``: the five sections together, read from and written to neat-python INI files.

Deliberate differences from neat-python 2.0.0, all stricter or more lenient in a documented way:
unknown keys are errors in every section (neat-python checks only [NEAT] and the three class
sections) and so are unknown sections; booleans accept every configparser word (1/yes/on/true...)
in every section; lists split on any whitespace; ``no_fitness_termination`` may be omitted
(default False, as before 2.0); values are range-checked (probabilities in [0, 1], min <= max ...),
and pop_size must be >= max(min_species_size, elitism). An omitted ``single_structural_mutation``
reads as False: neat-python 2.0.0 returns the raw default string 'false' there, which is truthy,
so it silently runs single-structural-mutation mode (and a truthy structural_mutation_surer).

One key is prosky's own (``EXTENSION_KEYS``): [DefaultGenome] ``enabled_crossover_disable_prob``,
whose default is neat-python 2.0's fixed rule. ``to_ini_string`` writes it only off that default, so
neat-python reads every INI written from a config it could run.
"""

from __future__ import annotations

import configparser
import dataclasses
import math
import os
import types
import typing
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from prosky.neat.sections import (
    EXTENSION_KEYS,
    ConfigError,
    GenomeConfig,
    NeatConfig,
    ReproductionConfig,
    SpeciesSetConfig,
    StagnationConfig,
)

SECTIONS: dict[str, tuple[str, type]] = {
    "NEAT": ("neat", NeatConfig),
    "DefaultGenome": ("genome", GenomeConfig),
    "DefaultSpeciesSet": ("species_set", SpeciesSetConfig),
    "DefaultStagnation": ("stagnation", StagnationConfig),
    "DefaultReproduction": ("reproduction", ReproductionConfig),
}
"""INI section name -> (Config attribute, dataclass)."""
_ATTR_TO_SECTION = {attr: name for name, (attr, _) in SECTIONS.items()}

#: The published code's NEAT config (pop 50, ReLU, full_direct, ...), shipped with prosky, unchanged.
PUBLISHED_INI = Path(__file__).resolve().parent.parent / "data" / "prosky-published.ini"
_TRUE = ("1", "yes", "true", "on")
_FALSE = ("0", "no", "false", "off")


def _field_types(cls: type) -> dict[str, Any]:
    hints = typing.get_type_hints(cls)
    return {f.name: hints[f.name] for f in dataclasses.fields(cls)}


def _coerce(section: str, key: str, tp: Any, value: Any) -> Any:
    """Convert an INI string (or a Python value from an override) to the field's type."""
    optional = isinstance(tp, types.UnionType) and type(None) in typing.get_args(tp)
    if optional:
        if value is None or (isinstance(value, str) and value.strip().lower() == "none"):
            return None
        tp = next(a for a in typing.get_args(tp) if a is not type(None))
    try:
        if tp is bool:
            if isinstance(value, bool):
                return value
            word = str(value).strip().lower()
            if word in _TRUE:
                return True
            if word in _FALSE:
                return False
            raise ValueError
        if tp is int:
            if isinstance(value, bool) or (isinstance(value, float) and not value.is_integer()):
                raise ValueError
            return int(value.strip()) if isinstance(value, str) else int(value)
        if tp is float:
            if isinstance(value, bool):
                raise ValueError
            return float(value)
        if tp is str:
            if not isinstance(value, str):
                raise ValueError
            return value.strip()
        if typing.get_origin(tp) is tuple:
            if isinstance(value, str):
                return tuple(value.split())
            if isinstance(value, list | tuple) and all(isinstance(v, str) for v in value):
                return tuple(value)
            raise ValueError
    except (TypeError, ValueError):
        name = {bool: "a boolean (true/false)", int: "an integer", float: "a number",
                str: "a string"}.get(tp, "a space-separated list of names")
        raise ConfigError(section, key, f"must be {name} (got {value!r})") from None
    raise AssertionError(f"unsupported field type {tp!r}")


def build_section(section: str, values: Mapping[str, Any]) -> Any:
    """Build one section dataclass from key -> value (strings or Python values), validated."""
    cls = SECTIONS[section][1]
    types_ = _field_types(cls)
    for key in values:
        if key not in types_:
            raise ConfigError(section, key, f"unknown key (not a neat-python {section} option)")
    required = [f.name for f in dataclasses.fields(cls)
                if f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING]
    for key in required:
        if key not in values:
            raise ConfigError(section, key, "missing required key")
    kwargs = {k: _coerce(section, k, types_[k], v) for k, v in values.items()}
    return cls(**kwargs)


def _format(value: Any) -> str:
    if isinstance(value, tuple):
        return " ".join(value)
    return str(value)


@dataclasses.dataclass(frozen=True)
class Config:
    """A complete NEAT configuration: the five neat-python sections."""

    neat: NeatConfig
    """The [NEAT] section."""
    genome: GenomeConfig
    """The [DefaultGenome] section."""
    species_set: SpeciesSetConfig
    """The [DefaultSpeciesSet] section."""
    stagnation: StagnationConfig
    """The [DefaultStagnation] section."""
    reproduction: ReproductionConfig
    """The [DefaultReproduction] section."""

    def __post_init__(self) -> None:
        need = max(self.reproduction.min_species_size, self.reproduction.elitism)
        if self.neat.pop_size < need:
            raise ConfigError("NEAT", "pop_size", f"must be >= max(min_species_size, elitism) = {need} "
                              f"(got {self.neat.pop_size})")

    @classmethod
    def from_ini(cls, path: str | os.PathLike[str]) -> Config:
        """Read a neat-python INI file (unchanged) and validate it."""
        if os.path.isdir(path):
            raise FileNotFoundError(f"{path} is a folder, not a config file")
        if not os.path.isfile(path):
            raise FileNotFoundError(f"No such config file: {os.path.abspath(path)}")
        try:
            with open(path, encoding="utf-8") as f:
                text = f.read()
        except UnicodeDecodeError as e:
            raise ValueError(f"{path} is not UTF-8 text ({e.reason} at byte {e.start})") from None
        return cls.from_string(text, source=str(path))

    @classmethod
    def from_string(cls, text: str, source: str = "<string>") -> Config:
        """Parse INI text with neat-python's configparser settings."""
        parser = configparser.ConfigParser()
        try:
            parser.read_string(text, source=source)
        except configparser.DuplicateOptionError as e:
            raise ConfigError(e.section, e.option, "key given twice") from None
        except configparser.DuplicateSectionError as e:
            raise ConfigError(e.section, None, "section given twice") from None
        except configparser.Error as e:
            raise ConfigError("?", None, f"not a valid INI file: {e}") from None
        for name in parser.sections():
            if name not in SECTIONS:
                raise ConfigError(name, None, "unknown section (expected " + ", ".join(SECTIONS) + ")")
        built = {}
        for name, (attr, _) in SECTIONS.items():
            if not parser.has_section(name):
                raise ConfigError(name, None, "missing required section")
            try:
                values = dict(parser.items(name, raw=False))
            except configparser.InterpolationError as e:
                raise ConfigError(name, e.option, f"bad value: {e}") from None
            built[attr] = build_section(name, values)
        return cls(**built)

    def with_overrides(self, overrides: Mapping[str, Mapping[str, Any]]) -> Config:
        """A changed copy: ``{"NEAT": {"pop_size": 500}, "DefaultGenome": {...}}``, validated."""
        if not isinstance(overrides, Mapping):
            raise TypeError(f"overrides: expected a mapping of section -> {{key: value}}, got "
                            f"{type(overrides).__name__}")
        changed = {}
        for section, values in overrides.items():
            if section not in SECTIONS:
                raise ConfigError(section, None, "unknown section (expected " + ", ".join(SECTIONS) + ")")
            try:
                values = dict(values)  # (a mapping, or (key, value) pairs)
            except (TypeError, ValueError):
                raise ConfigError(section, None, f"its overrides must be a mapping of key -> value (got "
                                  f"{values!r})") from None
            attr = SECTIONS[section][0]
            current = {f.name: getattr(getattr(self, attr), f.name)
                       for f in dataclasses.fields(getattr(self, attr))}
            current.update(values)
            changed[attr] = build_section(section, current)
        return dataclasses.replace(self, **changed)

    def replace(self, **section_overrides: Mapping[str, Any]) -> Config:
        """Like ``with_overrides`` but keyed by attribute: ``config.replace(neat={"pop_size": 5})``."""
        unknown = [k for k in section_overrides if k not in _ATTR_TO_SECTION]
        if unknown:
            raise ConfigError(unknown[0], None, "unknown section attribute (expected "
                              + ", ".join(_ATTR_TO_SECTION) + ")")
        return self.with_overrides({_ATTR_TO_SECTION[k]: v for k, v in section_overrides.items()})

    def differences(self, other: Config) -> list[str]:
        """``"[Section] key: mine -> theirs"`` for every key whose value differs from ``other``'s."""
        out = []
        for name, (attr, _) in SECTIONS.items():
            mine, theirs = getattr(self, attr), getattr(other, attr)
            for f in dataclasses.fields(mine):
                a, b = getattr(mine, f.name), getattr(theirs, f.name)
                if a != b:
                    out.append(f"[{name}] {f.name}: {_format(a)} -> {_format(b)}")
        return out

    def to_ini_string(self) -> str:
        """The config as neat-python INI text (every key written explicitly, but prosky's own keys
        only off their default)."""
        lines = []
        for name, (attr, _) in SECTIONS.items():
            lines.append(f"[{name}]")
            section = getattr(self, attr)
            for f in dataclasses.fields(section):
                value = getattr(section, f.name)
                if value is None or (f.name in EXTENSION_KEYS and value == f.default):
                    continue
                if isinstance(value, float) and math.isinf(value):
                    value = "inf" if value > 0 else "-inf"
                lines.append(f"{f.name} = {_format(value)}")
            lines.append("")
        return "\n".join(lines)

    def save_ini(self, path: str | os.PathLike[str]) -> None:
        """Write ``to_ini_string()`` to path."""
        with open(path, "w", encoding="utf-8") as f:
            f.write(self.to_ini_string())
