"""Robot descriptions: finding ``--robot NAME``, parsing ``robot.yaml`` once, strictly.

A robot description (``robots/<name>/robot.yaml``) names the model file (URDF), binds
the spec's resources to it (joints, and named links such as a leg's ``foot``; or the
body orientation), binds each spec law to a registered law *kind*, names the robot's
own Python module (its :class:`~dedsctl.control.law.Body` and laws) and its default
spec, and holds the physics, execution and robot settings.  Unknown keys, wrong types,
joints or links the URDF lacks, a missing module or spec are one-line user errors with
``file:line:col``.  Lookup order for a name:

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
from dataclasses import dataclass, replace
from pathlib import Path
from types import ModuleType
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError

from dedsctl.backends.urdf import UrdfModel, load_urdf
from dedsctl.errors import Position, UserError
from dedsctl.fileio import file_sha256
from dedsctl.packaged import robots_dir
from dedsctl.spec.yamlpos import Located, load_yaml


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class ResourceBinding(_Strict):
    """One spec resource on the model: motor variables (joints) and named links, or the base heading."""

    joints: list[str] = Field(default_factory=list, description="URDF joints this resource actuates.")
    links: dict[str, str] = Field(
        default_factory=dict, description="role -> URDF link (e.g. foot: leg0_foot)."
    )
    body_orientation: Literal["yaw"] | None = Field(
        default=None, description="The resource is the base heading."
    )


class LawBinding(_Strict):
    """A spec law bound to a registered law kind (implemented in the robot's module)."""

    kind: str


class PhysicsSettings(_Strict):
    """The simulated world (the PyBullet backend reads these)."""

    time_step: float = Field(1.0 / 240.0, gt=0)
    solver_iterations: int = Field(150, ge=1)
    control_every: int = Field(2, ge=1, description="physics steps per control tick")
    gravity: float = 9.81
    friction: float = Field(1.0, ge=0, description="lateral friction of the ground and of the tracked links")
    rolling_friction: float = Field(
        0.0005, ge=0, description="of the tracked links (a planted foot must not roll)"
    )
    spinning_friction: float = Field(0.001, ge=0, description="of the tracked links (nor pivot)")
    motor_force: float = Field(3.0, gt=0, description="N m, per joint")
    position_gain: float = Field(0.3, gt=0)
    velocity_gain: float = Field(1.0, ge=0)


class ExecutionModel(_Strict):
    """:class:`dedsctl.control.runtime.ExecutionSettings` as the description spells it."""

    timeout: float = Field(2.5, gt=0)
    settle: float = Field(0.15, gt=0)
    observe_window: float = Field(0.1, gt=0)
    conv_window: float = Field(0.12, gt=0)
    conv_eps: float = Field(-1e-4, le=0)
    conv_relative: bool = True
    min_time: float = Field(0.15, ge=0)
    reset_settle: float = Field(0.4, ge=0)
    damping: float = Field(1e-3, ge=0)


class RobotFile(_Strict):
    """The schema of ``robot.yaml``."""

    name: str = Field(pattern=r"^[A-Za-z0-9_.\-]+$")
    description: str | None = None
    urdf: str
    base_link: str = "base_link"
    module: str = Field(description="The robot's Python module (body and laws), relative to robot.yaml.")
    spec: str | None = Field(default=None, description="The robot's default spec, relative to robot.yaml.")
    gaits: str | None = Field(default=None, description="Hand-written gaits, relative to robot.yaml.")
    resources: dict[str, ResourceBinding] = Field(min_length=1)
    laws: dict[str, LawBinding] = Field(min_length=1)
    physics: PhysicsSettings = Field(default_factory=PhysicsSettings)
    execution: ExecutionModel = Field(default_factory=ExecutionModel)
    settings: dict[str, Any] = Field(
        default_factory=dict, description="Validated by the robot module's Body."
    )


@dataclass(frozen=True)
class RobotDescription:
    """A parsed, validated robot description (built only by :func:`load_robot`)."""

    name: str
    path: Path  # the robot.yaml
    file: RobotFile
    urdf: UrdfModel
    module: ModuleType
    settings: Any  # the module's Body.settings_model instance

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
        e = min(err.errors(), key=lambda e: (e["type"] != "extra_forbidden", len(e["loc"])))
        loc = (*prefix, *e["loc"])
        where = ".".join(str(p) for p in loc)
        if e["type"] == "extra_forbidden":
            msg = f"unknown key {loc[-1]!r}" + (f" in {'.'.join(map(str, loc[:-1]))}" if len(loc) > 1 else "")
            pos = located.position(loc)
        else:
            msg = f"missing key {where!r}" if e["type"] == "missing" else f"{where}: {e['msg']}"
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
    """The Python module a ``robot.yaml`` names in ``module:`` (imported once per file per process)."""
    located = load_yaml(robot_yaml)
    rel = located.data.get("module") if isinstance(located.data, dict) else None
    if not isinstance(rel, str):
        raise UserError("the robot description names no module", located.position(()))
    name = str(located.data.get("name", robot_yaml.parent.name))
    return _load_module(robot_yaml.parent / rel, name, located.position(("module",)))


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
    for res, b in f.resources.items():
        if b.body_orientation is not None and (b.joints or b.links):
            raise UserError(
                f"resource '{res}' binds both body_orientation and joints/links", at("resources", res)
            )
        if b.body_orientation is None and not b.joints:
            raise UserError(
                f"resource '{res}' binds neither joints nor body_orientation", at("resources", res)
            )
        for i, j in enumerate(b.joints):
            if j not in urdf.joints:
                raise UserError(
                    f"resource '{res}' names joint '{j}' that {urdf_path.name} lacks",
                    at("resources", res, "joints", i),
                )
        for role, link in b.links.items():
            if link not in urdf.links:
                raise UserError(
                    f"resource '{res}' names {role} link '{link}' that {urdf_path.name} lacks",
                    at("resources", res, "links", role),
                )
    for key in ("spec", "gaits"):
        rel = getattr(f, key)
        if rel is not None and not (path.parent / rel).is_file():
            raise UserError(f"{key} file '{rel}' not found", at(key))
    module = _load_module(path.parent / f.module, f.name, at("module"))
    body_cls = module.BODY
    settings = validate(body_cls.settings_model, f.settings, located, ("settings",))
    desc = RobotDescription(f.name, path, f, urdf, module, settings)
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
