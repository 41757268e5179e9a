"""Robot descriptions: finding ``--robot NAME``, parsing ``robot.yaml`` once, strictly.

A robot description (``robots/<name>/robot.yaml``, schema in :mod:`dedsctl.backends.robotfile`)
names the main model file (URDF) and any further models of the world (``models:``, with base
poses), binds the spec's resources to a model's joints and named links (a leg's ``foot``, a
hand; or the body orientation), binds each spec law to a registered law *kind*, names the
robot's own Python module or package (its :class:`~dedsctl.control.law.Body` and laws), its
default spec, gaits or programs, and holds the physics, execution and robot settings.  Unknown
keys, wrong types, joints or links the named model lacks, a missing model, module or spec are
one-line user errors with ``file:line:col``.  Lookup order for a name:

1. a path to a ``robot.yaml`` file or to a directory holding one;
2. each directory in ``DEDSCTL_ROBOT_PATH`` (os.pathsep separated), as ``<dir>/<name>/robot.yaml``;
3. the robots that ship with dedsctl (:func:`dedsctl.packaged.robots_dir`).
"""

from __future__ import annotations

import hashlib
import importlib
import importlib.util
import os
import sys
from dataclasses import dataclass, field, replace
from pathlib import Path
from types import ModuleType
from typing import Any

from pydantic import BaseModel, ValidationError

from dedsctl.backends.robotfile import (  # noqa: F401 (the schema, re-exported)
    ExecutionModel,
    LawBinding,
    ModelBinding,
    PhysicsSettings,
    ResourceBinding,
    RobotFile,
    resolve_model_path,
)
from dedsctl.backends.urdf import UrdfModel, load_urdf
from dedsctl.errors import Position, UserError
from dedsctl.fileio import file_sha256
from dedsctl.packaged import robots_dir
from dedsctl.spec.yamlpos import Located, load_yaml


@dataclass(frozen=True)
class RobotDescription:
    """A parsed, validated robot description (built only by :func:`load_robot`)."""

    name: str
    path: Path  # the robot.yaml
    file: RobotFile
    urdf: UrdfModel
    module: ModuleType
    settings: Any  # the module's Body.settings_model instance
    models: dict[str, UrdfModel] = field(default_factory=dict)  # the further models, by name

    @property
    def resources(self) -> dict[str, ResourceBinding]:
        return self.file.resources

    @property
    def laws(self) -> dict[str, LawBinding]:
        return self.file.laws

    @property
    def joint_limits(self) -> dict[str, tuple[float, float]]:
        return {n: (j.lower, j.upper) for n, j in self.urdf.joints.items()}

    def resolve(self, relative: str) -> Path:
        return (self.path.parent / relative).resolve()

    @property
    def spec_path(self) -> Path | None:
        return self.resolve(self.file.spec) if self.file.spec else None

    @property
    def gaits_path(self) -> Path | None:
        return self.resolve(self.file.gaits) if self.file.gaits else None

    @property
    def programs_path(self) -> Path | None:
        return self.resolve(self.file.programs) if self.file.programs else None

    def model_path(self, name: str) -> Path:
        """The file of model ``name`` (of ``models:``), pybullet_data paths resolved."""
        return resolve_model_path(self.file.models[name].urdf, self.path.parent)

    def with_settings(self, **overrides: Any) -> RobotDescription:
        """The same robot with some of its ``settings:`` replaced (validated like the file)."""
        model = self.body_class().settings_model
        try:
            settings = model.model_validate({**self.settings.model_dump(), **overrides})
        except ValidationError as err:
            raise UserError(
                f"invalid robot setting: {err.errors()[0]['msg']}", Position(str(self.path))
            ) from None
        return replace(self, settings=settings)

    def body_class(self) -> type:
        return self.module.BODY  # type: ignore[no-any-return]

    def fingerprint(self) -> dict[str, Any]:
        """Where the description, its model and module are, with hashes (a run's config records it)."""
        files = {"path": self.path, "model": self.urdf.path, "module": Path(str(self.module.__file__))}
        out: dict[str, Any] = {}
        for key, p in files.items():
            out[key] = str(p)
            out[f"{key}_sha256" if key != "path" else "sha256"] = file_sha256(p)
        if files["module"].name == "__init__.py":  # a package: every module of it counts
            parts = sorted(files["module"].parent.glob("*.py"))
            joined = "".join(f"{q.name}:{file_sha256(q)}\n" for q in parts)
            out["module_sha256"] = hashlib.sha256(joined.encode()).hexdigest()
        return out


# -- finding -------------------------------------------------------------------------------
def robot_search_path() -> list[Path]:
    dirs = [Path(p) for p in os.environ.get("DEDSCTL_ROBOT_PATH", "").split(os.pathsep) if p]
    packaged = robots_dir()
    return [*dirs, *([packaged] if packaged is not None else [])]


def available_robots() -> list[str]:
    names: set[str] = set()
    for d in robot_search_path():
        if d.is_dir():
            names.update(p.parent.name for p in d.glob("*/robot.yaml"))
    return sorted(names)


def find_robot(name: str) -> Path:
    """Path of the ``robot.yaml`` for ``name`` (a name or a path); UserError if there is none."""
    p = Path(name)
    if p.suffix in (".yaml", ".yml") and p.is_file():
        return p.resolve()
    if p.is_dir() and (p / "robot.yaml").is_file():
        return (p / "robot.yaml").resolve()
    for d in robot_search_path():
        cand = d / name / "robot.yaml"
        if cand.is_file():
            return cand.resolve()
    known = ", ".join(available_robots()) or "none"
    raise UserError(f"unknown robot '{name}' (known robots: {known})")


# -- parsing -------------------------------------------------------------------------------
def validate(model: type[BaseModel], data: Any, located: Located, prefix: tuple[str | int, ...] = ()) -> Any:
    """``model.model_validate(data)``; the first error as a UserError at its YAML position."""
    try:
        return model.model_validate(data)
    except ValidationError as err:
        extra = ("extra_forbidden", "unexpected_keyword_argument")  # a model's, a dataclass's
        e = min(err.errors(), key=lambda e: (e["type"] not in extra, len(e["loc"])))
        loc = (*prefix, *e["loc"])
        where = ".".join(str(p) for p in loc)
        if e["type"] in extra:
            msg = f"unknown key {loc[-1]!r}" + (f" in {'.'.join(map(str, loc[:-1]))}" if len(loc) > 1 else "")
            pos = located.position(loc)
        else:
            if e["type"] == "missing" and isinstance(loc[-1], int):  # a short tuple
                msg = f"{'.'.join(str(p) for p in loc[:-1])}: too few items (item {loc[-1]} is missing)"
            else:
                text = "should be a mapping" if e["type"] == "model_type" else e["msg"]  # not a class name
                msg = f"missing key {where!r}" if e["type"] == "missing" else f"{where}: {text}"
            value = (*loc, "__value__")
            pos = located.position(value if value in located.positions else loc)
        raise UserError(msg, pos) from None


_MODULES: dict[Path, ModuleType] = {}


def _load_module(path: Path, robot: str, pos: Position) -> ModuleType:
    """Import the robot's own module from its file (once per file per process)."""
    path = path.resolve()
    if path in _MODULES:
        return _MODULES[path]
    if not path.is_file():
        raise UserError(f"robot module '{path.name}' not found", pos)
    digest = hashlib.sha256(str(path).encode()).hexdigest()[:10]
    name = f"dedsctl_robot_{robot.replace('-', '_').replace('.', '_')}_{digest}"
    package = path.name == "__init__.py"  # a robot of several modules is a package (relative imports)
    shipped = robots_dir()
    if package and shipped is not None and path.parent.parent == shipped.resolve():
        # a shipped package has one name (dedsctl.robots.NAME), so its laws register once
        try:
            module = importlib.import_module(f"dedsctl.robots.{path.parent.name}")
        except ValueError as err:
            raise UserError(f"robot module '{path.parent.name}': {err}", pos) from None
        return _checked(module, path, pos)
    locations = [str(path.parent)] if package else None
    spec = importlib.util.spec_from_file_location(name, path, submodule_search_locations=locations)
    if spec is None or spec.loader is None:
        raise UserError(f"cannot import robot module '{path.name}'", pos)
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module  # dataclasses and pickling look modules up by name
    try:
        spec.loader.exec_module(module)
    except ValueError as err:  # e.g. a law kind another module already implements
        del sys.modules[name]
        raise UserError(f"robot module '{path.name}': {err}", pos) from None
    except Exception:
        del sys.modules[name]
        raise
    return _checked(module, path, pos)


def _checked(module: ModuleType, path: Path, pos: Position) -> ModuleType:
    if not isinstance(getattr(module, "BODY", None), type):
        raise UserError(f"robot module '{path.name}' defines no BODY (its Body class)", pos)
    _MODULES[path] = module
    return module


def robot_module(robot_yaml: Path) -> ModuleType:
    """The Python module a robot description names in ``module:`` (imported once per file per process)."""
    return load_robot(str(robot_yaml)).module


_PARSED: dict[tuple[Path, int], RobotDescription] = {}


def load_robot(name: str) -> RobotDescription:
    """Find, parse and validate a robot description (once per file version) against its URDF and module."""
    path = find_robot(name)
    try:
        key = (path, path.stat().st_mtime_ns)
    except OSError:
        key = (path, -1)
    if key not in _PARSED:
        _PARSED[key] = _parse_robot(path)
    return _PARSED[key]


def _parse_robot(path: Path) -> RobotDescription:
    located = load_yaml(path)
    if not isinstance(located.data, dict):
        raise UserError(
            "a robot description is a mapping with 'name', 'urdf', 'module', …", located.position(())
        )
    f: RobotFile = validate(RobotFile, located.data, located)

    def at(*key: str | int) -> Position:
        value = (*key, "__value__")
        return located.position(value if value in located.positions else key)

    urdf_path = (path.parent / f.urdf).resolve()
    if not urdf_path.is_file():
        raise UserError(f"robot model '{f.urdf}' not found", at("urdf"))
    urdf = load_urdf(urdf_path)
    if f.base_link not in urdf.links:
        raise UserError(f"base_link '{f.base_link}' is not a link of {urdf_path.name}", at("base_link"))
    models: dict[str, UrdfModel] = {}
    for name, m in f.models.items():
        model_path = resolve_model_path(m.urdf, path.parent)
        if not model_path.is_file():
            raise UserError(f"model '{name}': file '{m.urdf}' not found", at("models", name, "urdf"))
        models[name] = load_urdf(model_path)
    for res, b in f.resources.items():
        if b.body_orientation is not None and (b.joints or b.links):
            raise UserError(
                f"resource '{res}' binds both body_orientation and joints/links", at("resources", res)
            )
        if b.body_orientation is None and not b.joints:
            raise UserError(
                f"resource '{res}' binds neither joints nor body_orientation", at("resources", res)
            )
        if b.model is not None and b.model not in models:
            known = ", ".join(models) or "none"
            raise UserError(
                f"resource '{res}' names model '{b.model}' that models: lacks (models: {known})",
                at("resources", res, "model"),
            )
        own = models[b.model] if b.model is not None else urdf
        own_name = own.path.name if b.model is None else f"model '{b.model}' ({own.path.name})"
        for i, j in enumerate(b.joints):
            if j not in own.joints:
                raise UserError(
                    f"resource '{res}' names joint '{j}' that {own_name} lacks",
                    at("resources", res, "joints", i),
                )
        for role, link in b.links.items():
            if link not in own.links:
                raise UserError(
                    f"resource '{res}' names {role} link '{link}' that {own_name} lacks",
                    at("resources", res, "links", role),
                )
    for key in ("spec", "gaits", "programs"):
        rel = getattr(f, key)
        if rel is not None and not (path.parent / rel).is_file():
            raise UserError(f"{key} file '{rel}' not found", at(key))
    module = _load_module(path.parent / f.module, f.name, at("module"))
    body_cls = module.BODY
    settings = validate(body_cls.settings_model, f.settings, located, ("settings",))
    desc = RobotDescription(f.name, path, f, urdf, module, settings, models)
    from dedsctl.control.law import law_class, law_kinds

    for law, b in f.laws.items():
        if law_class(b.kind) is None:
            raise UserError(
                f"law '{law}' is bound to unknown kind '{b.kind}' (known: {', '.join(law_kinds())})",
                at("laws", law, "kind"),
            )
    return desc


def resolve_spec(robot: str, spec: str | Path | None) -> Path:
    """The spec a run on ``robot`` uses: ``--spec``, else the description's ``spec:``."""
    if spec is not None:
        p = Path(spec)
        if not p.is_file():
            raise UserError(f"spec file {spec} does not exist")
        return p.resolve()
    desc = load_robot(robot)
    if desc.spec_path is None:
        raise UserError(f"robot '{desc.name}' names no spec in {desc.path.name}; pass --spec FILE")
    return desc.spec_path
