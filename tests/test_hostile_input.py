"""Hostile input: bounded work on any YAML, strict types, names, and one line for every error."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest
from click.testing import CliRunner

from dedsctl.cli import main
from dedsctl.spec import load_spec, loads_spec
from dedsctl.spec.yamlpos import MAX_ALIASES, MAX_BYTES, MAX_DEPTH, MAX_VALUES

ROOT = Path(__file__).resolve().parents[1]
TINY = """\
name: tiny
resources:
  arm: [a0, a1]
laws:
  reach:
    input: {type: arm, size: 1}
    output: {type: arm, size: 1, from: input}
predicates:
  p1: {law: reach, input: [a0]}
  p2: {law: reach, input: [a1]}
concurrency: 2
constraints:
  safety:
    one: p1 | p2
"""


def run(*args):
    return CliRunner().invoke(main, [str(a) for a in args])


def one_line(r) -> str:
    lines = r.stderr.strip().splitlines()
    assert r.exception is None or isinstance(r.exception, SystemExit), (r.output, r.exception)
    assert r.exit_code == 2 and len(lines) == 1 and "Traceback" not in r.output, r.output
    return lines[0]


def validate(tmp_path: Path, content: str | bytes, name: str = "spec.yaml") -> str:
    f = tmp_path / name
    f.write_bytes(content.encode() if isinstance(content, str) else content)
    return one_line(run("validate", f))


# --------------------------------------------------------------------------- item 6: YAML bounded
def _laughs(levels: int = 9) -> str:
    doc = 'a: &a ["lol","lol","lol","lol","lol","lol","lol","lol","lol"]\n'
    prev = "a"
    for i in range(levels):
        name = chr(ord("b") + i)
        doc += f"{name}: &{name} [" + ", ".join([f"*{prev}"] * 9) + "]\n"
        prev = name
    return doc


@pytest.mark.parametrize(
    "doc, message",
    [
        (_laughs(), f"YAML aliases expand to more than {MAX_VALUES:,} values"),
        ("a: &a [*a]\n", "recursive YAML alias"),
        ("a: &a {b: *a}\n", "recursive YAML alias"),
        ("a: " + "[" * 100_000 + "]" * 100_000 + "\n", f"nested more than {MAX_DEPTH} levels deep"),
        ("a: " + "{b: " * 5000 + "1" + "}" * 5000 + "\n", f"nested more than {MAX_DEPTH} levels deep"),
        ("".join("  " * i + f"k{i}:\n" for i in range(100)) + "  " * 100 + "x\n", "nested more than"),
        ("".join(f"a{i}: &a{i} [{f'*a{i - 1}' if i else 1}]\n" for i in range(100)), "after aliases expand"),
        (
            "x: &x 1\ny: [" + ", ".join(["*x"] * (MAX_ALIASES + 1)) + "]\n",
            f"more than {MAX_ALIASES:,} YAML aliases",
        ),
        ("name: !!int abc\n", "bad value: invalid literal for int()"),
        ("name: !!bool maybe\n", "bad value"),
        ("name: x\nconcurrency: " + "9" * 5000 + "\n", "a number too long to read"),
        ("name: x\nresources:\n  true: [a]\n", "YAML reads the key 'true' as bool, not a name; quote it"),
        ("name: x\nresources:\n  1: [a]\n", "YAML reads the key '1' as int"),
        ("name: x\n  bad: indent\n", "malformed YAML"),
    ],
)
def test_hostile_yaml_ends_fast_in_one_line(tmp_path, doc, message):
    line = validate(tmp_path, doc)
    assert message in line and line.startswith(str(tmp_path / "spec.yaml") + ":"), line


def test_nul_and_non_utf8_bytes_have_a_position(tmp_path):
    assert validate(tmp_path, b"name: x\nres\x00ources: 1\n").endswith(
        "spec.yaml:2:4: NUL byte in a text file"
    )
    assert validate(tmp_path, b"name: caf\xe9\n").endswith("spec.yaml:1:10: not UTF-8 text (byte 0xe9)")
    with pytest.raises(Exception, match="NUL byte"):
        loads_spec("name: x\x00\n", "<string>")


def test_size_limit_and_special_files(tmp_path):
    big = "name: tiny\n" + "# " + "x" * MAX_BYTES + "\n"
    assert f"larger than the limit of {MAX_BYTES:,} bytes" in validate(tmp_path, big)
    assert "larger than the limit" in one_line(run("validate", "/dev/zero"))
    assert "is a directory" in one_line(run("validate", tmp_path))
    dangling = tmp_path / "dangling.yaml"
    dangling.symlink_to(tmp_path / "nowhere.yaml")
    assert "symbolic link to nothing" in one_line(run("validate", dangling))
    assert "cannot read" in one_line(run("validate", "/proc/self/mem"))


def test_limits_are_documented():
    doc = (ROOT / "docs" / "spec.md").read_text()
    for figure in (f"{MAX_BYTES:,}", str(MAX_DEPTH), f"{MAX_ALIASES:,}", f"{MAX_VALUES:,}"):
        assert figure in doc, figure


# --------------------------------------------------------------------------- item 7: concurrency
@pytest.mark.parametrize("value", ["100000000", "12345678901234567890123456"])
def test_a_huge_concurrency_is_clamped_with_a_note(tmp_path, value):
    f = tmp_path / "spec.yaml"
    f.write_text(TINY.replace("concurrency: 2", f"concurrency: {value}"))
    r = run("synthesize", f, "--json")
    assert r.exit_code == 0
    note = r.stderr.strip().splitlines()
    assert len(note) == 1 and note[0].startswith(f"{f}:11:14: note: concurrency")
    assert "exceeds the number of controllers (2); using 2" in note[0]
    g = tmp_path / "two.yaml"
    g.write_text(TINY)
    same = json.loads(run("synthesize", g, "--json").stdout)
    got = json.loads(r.stdout)
    for key in ("concurrent_controllers", "admissible_states", "actions", "transitions"):
        assert got[key] == same[key]
    assert load_spec(f).concurrency == 2 and load_spec(f).safety  # clamped, expressions kept


@pytest.mark.parametrize("value", ["true", '"3"', "2.5", "0", "-1", "[2]", "null"])
def test_concurrency_is_a_strict_integer(tmp_path, value):
    line = validate(tmp_path, TINY.replace("concurrency: 2", f"concurrency: {value}"))
    assert ":11:14: concurrency:" in line


@pytest.mark.parametrize("value", ["true", '"1"', "1.0"])
def test_signature_sizes_are_strict_integers(tmp_path, value):
    line = validate(
        tmp_path, TINY.replace("input: {type: arm, size: 1}", f"input: {{type: arm, size: {value}}}")
    )
    assert "laws.reach.input.size: Input should be a valid integer" in line and ":6:" in line


# --------------------------------------------------------------------------- item 12: names
@pytest.mark.parametrize("old, new, what", [
    ("  arm: [a0, a1]", '  arm: ["", a1]', "resource name ''"),
    ("  arm: [a0, a1]", '  arm: ["leg<|0", a1]', "resource name 'leg<|0'"),
    ("  arm: [a0, a1]", '  arm: ["a 0", a1]', "resource name 'a 0'"),
    ("  arm: [a0, a1]", '  arm: ["a\\n0", a1]', "resource name 'a\\n0'"),
    ("  arm: [a0, a1]", '  "a->m": [a0, a1]', "resource pool name 'a->m'"),
    ("  reach:", '  "re ach":', "law name 're ach'"),
    ("  p1: {law", '  "p 1": {law', "predicate name 'p 1'"),
    ("  p1: {law", '  "p->1": {law', "predicate name 'p->1'"),
    ("    one: p1 | p2", '    "one two": p1 | p2', "constraint name 'one two'"),
])
def test_bad_names_are_refused_at_their_position(tmp_path, old, new, what):
    assert old in TINY
    line = validate(tmp_path, TINY.replace(old, new, 1))
    assert f"{what} is not a name: names match" in line
    lineno = next(i for i, ln in enumerate(TINY.replace(old, new, 1).splitlines(), 1) if new.strip() in ln)
    assert f"spec.yaml:{lineno}:" in line


def test_dots_and_dashes_are_fine_outside_expressions(tmp_path):
    spec = (
        TINY.replace("a0", "arm-0.left")
        .replace("reach:", "reach.v2:")
        .replace("law: reach", "law: reach.v2")
        .replace("one:", "one-of.two:")
    )
    f = tmp_path / "spec.yaml"
    f.write_text(spec)
    assert run("validate", f).exit_code == 0
    r = run("explain", f, "--state", "10", "--action", "reach.v2(arm-0.left)->arm-0.left")
    assert r.exit_code == 0 and "reach.v2(arm-0.left)->arm-0.left" in r.stdout


def test_dotted_and_dashed_predicates_read_in_expressions(tmp_path):
    """`p-1->p.2` is `p-1 -> p.2`: the same supervisor as the spec with plain names `p1 -> p2`."""
    figures = []
    for a, b in (("p1", "p2"), ("p-1", "p.2")):
        f = tmp_path / f"{a}.yaml"
        f.write_text(TINY.replace("p1", a).replace("p2", b) + f"    two: {a}->{b}\n")
        r = run("synthesize", f, "--json")
        assert r.exit_code == 0, r.output
        figures.append({k: v for k, v in json.loads(r.stdout).items() if isinstance(v, int)})
    assert figures[0] == figures[1] and figures[0]["admissible_states"] == 2  # 01 and 11


def test_names_are_documented():
    doc = (ROOT / "docs" / "spec.md").read_text()
    assert "[A-Za-z_][A-Za-z0-9_.-]*" in doc


# --------------------------------------------------------------------------- items 10, 11, 13: options
@pytest.mark.parametrize("args, message", [
    (["validate"], "Missing argument 'SPEC'"),
    (["export", "x.json"], "Missing option '--format'"),
    (["export", "x.json", "--format", "gif"], "Invalid value for '--format'"),
    (["simulate", "--steps", "abc"], "Invalid value for '--steps'"),
    (["simulate", "--seed", "-5"], "Invalid value for '--seed'"),
    (["learn", "--bogus"], "No such option '--bogus'"),
    (["nosuchcommand"], "No such command 'nosuchcommand'"),
])
def test_click_usage_errors_are_one_line(args, message):
    line = one_line(run(*args))
    assert line.startswith("dedsctl: ") and message in line


def test_synthesize_states_or_max_edges_without_out_is_refused(tmp_path):
    f = tmp_path / "spec.yaml"
    f.write_text(TINY)
    assert "--states shapes the automaton" in one_line(run("synthesize", f, "--states", "!"))
    assert "--max-edges shapes the automaton" in one_line(run("synthesize", f, "--max-edges", "3"))


@pytest.fixture
def no_simulator(monkeypatch):
    import dedsctl.backends.pybullet as pbmod

    def refuse(*a, **k):
        raise AssertionError("the simulator was started")

    monkeypatch.setattr(pbmod, "PyBulletBackend", refuse)


@pytest.mark.parametrize("content, message, where", [
    ('{\n  "11001": "contact(leg1,leg2,leg3)->leg1",\n  "11000": "fly"\n}', "unknown action 'fly'", ":3:12"),
    ('{"11001": ["contact(leg1,leg2,leg3)->leg1", "walk <| run"]}', "unknown action 'walk <| run'", ":1:45"),
    ('{\n "1x001": "walk"}', "'1x001' is not a state of the spec", ":2:2"),
    ('{"11001": 3}', "must be an action name or a list of names", ":1:2"),
    ('[1, 2]', "a policy is a JSON object", ""),
    ("[" * 100_000, "nested too deeply", ""),
])
def test_a_policy_file_naming_unknown_actions_is_refused(tmp_path, no_simulator, content, message, where):
    f = tmp_path / "policy.json"
    f.write_text(content)
    line = one_line(run("simulate", "--policy", f, "--steps", "1"))
    assert message in line and line.startswith(f"{f}{where}")


def test_policy_file_io_errors(tmp_path, no_simulator):
    assert "is a directory" in one_line(run("simulate", "--policy", tmp_path, "--steps", "1"))
    (tmp_path / "latin.json").write_bytes(b'{"11001": "caf\xe9"}')
    assert "not UTF-8" in one_line(run("simulate", "--policy", tmp_path / "latin.json", "--steps", "1"))


def test_learn_task_must_be_a_task_or_a_reward_function(tmp_path, monkeypatch):
    import dedsctl.learning.trials as cli_learn  # the backend seam lives with the trials

    monkeypatch.setattr(cli_learn, "make_backend", lambda *a: pytest.fail("the simulator was started"))
    for task, message in (
        ("os:system", "neither a Task nor a Python reward function"),
        ("math:pi", "neither a Task"),
        ("collections:OrderedDict", "neither a Task"),
        ("no_such_module_x:f", "cannot load task"),
        ("os.path:samefile", "takes one argument"),
    ):
        line = one_line(run("learn", "--robot", "quadruped", "--task", task, "--out", tmp_path / "o"))
        assert message in line, (task, line)
    assert not (tmp_path / "o").exists()


def test_learn_out_is_checked_before_the_simulator(tmp_path, monkeypatch):
    import dedsctl.learning.trials as cli_learn  # the backend seam lives with the trials

    monkeypatch.setattr(cli_learn, "make_backend", lambda *a: pytest.fail("the simulator was started"))
    assert "cannot write" in one_line(run("learn", "--robot", "quadruped", "--out", "/proc/dedsctl-run"))
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "notes.txt").write_text("x")
    assert "not a dedsctl learning run" in one_line(
        run("learn", "--robot", "quadruped", "--out", mine, "--force")
    )


def test_the_pybullet_banner_stays_out_of_stdout_and_stderr():
    script = "import sys; from dedsctl.cli import main; main(sys.argv[1:])"
    r = subprocess.run([sys.executable, "-c", script, "simulate", "--steps", "0", "--json"],
                       capture_output=True, text=True, timeout=300, cwd=ROOT)
    assert r.returncode == 0, r.stderr
    assert r.stderr == ""
    assert [json.loads(ln)["summary"] for ln in r.stdout.splitlines()] == [True]


# -- Dexter's robot.yaml: a robot of several models read by the shared schema -----------------
DEXTER = ROOT / "robots" / "dexter"


def dexter_copy(tmp_path: Path, old: str, new: str, mark: str | None = None) -> tuple[Path, str]:
    """Dexter's description in tmp_path, its files referenced absolutely, ``old`` -> ``new`` once;
    returns the file and ``file:line:col`` of ``mark`` (default ``new``), where the error must point."""
    text = (DEXTER / "robot.yaml").read_text()
    for rel in ("__init__.py", "head.urdf", "programs.yaml", "table.urdf", "window.urdf", "ball.urdf"):
        text = text.replace(f": {rel}", f": {DEXTER / rel}")
    assert text.count(old) == 1, old
    text = text.replace(old, new)
    mark = mark or new
    assert text.count(mark) == 1, mark
    at = text.index(mark)
    line = text.count("\n", 0, at) + 1
    col = at - (text.rfind("\n", 0, at) + 1) + 1
    f = tmp_path / "robot.yaml"
    f.write_text(text)
    return f, f"{f}:{line}:{col}:"


@pytest.mark.parametrize("old, new, mark, message", [
    ("panda_finger_joint1,", "panda_fingr_joint1,", "panda_fingr_joint1",
     "names joint 'panda_fingr_joint1' that model 'left_arm' (panda.urdf) lacks"),
    ("hand: panda_grasptarget", "hand: panda_grasptargt", "panda_grasptargt",
     "hand link 'panda_grasptargt' that model 'left_arm'"),
    ("left_arm\n    joints: [panda_joint1", "left_armm\n    joints: [panda_joint1", "left_armm",
     "names model 'left_armm' that models: lacks"),
    ("ball.urdf, base", "bal.urdf, base", f"{DEXTER}/bal.urdf", "bal.urdf' not found"),
    ("[0.0, -0.30, 0.45]", "[0.0, -0.30]", "base: [0.0, -0.30]", "models.right_arm.base: too few items"),
    ("cond: {kind: cond}", "cond: {kind: kond}", "kond", "unknown kind 'kond'"),
    ("tilt_offset: 0.08", "tilt_ofset: 0.08", None, "unknown key 'tilt_ofset' in settings.world"),
    ("present: 0.3", "present: 1.3", "1.3", "less than or equal to 1"),
    ("entities: [patch]", "entities: [patchh]", "patchh", "feature 'blue' names entity 'patchh'"),
    ("saccade_gain: 6.0", "saccade_gian: 6.0", None, "unknown key 'saccade_gian' in settings.law_settings"),
    ("f_ref: 5.0", "f_ref: five", "five", "settings.law_settings.f_ref"),
    ("control_every: 4 ", "control_every: 0 ", "0            # physics steps", "physics.control_every"),
])
def test_dexter_description_errors_are_positioned(tmp_path, old, new, mark, message):
    from dedsctl.errors import UserError
    from dedsctl.robots.dexter.settings import load_settings

    f, where = dexter_copy(tmp_path, old, new, mark)
    with pytest.raises(UserError) as err:
        load_settings(f)
    text = str(err.value)
    assert message in text and "\n" not in text, text
    assert text.startswith(where), (text, where)


def test_dexter_missing_model_and_cli_line(tmp_path):
    f, where = dexter_copy(tmp_path, "  window: {urdf:", "  windoww: {urdf:", "left_arm: {urdf")
    spec = ROOT / "specs" / "dexter-stage1.yaml"
    r = run("simulate", "--robot", f, "--spec", spec, "--episodes", "1")
    line = one_line(r)
    assert r.exit_code == 2 and "models lacks 'window'" in line, r.output
    assert line.startswith(f"dedsctl: {where}") or line.startswith(where), (line, where)


def test_dexter_execution_constant_is_the_packaged_description():
    from dedsctl.robots.dexter.session import DEXTER_EXECUTION
    from dedsctl.robots.dexter.settings import load_settings

    assert load_settings(DEXTER / "robot.yaml").execution == DEXTER_EXECUTION
