"""Docs that run: every fenced code block of the READMEs is executed or checked here, so a
documented command cannot rot.

- ``python`` blocks run, in order, as one script per document.
- ``sh`` blocks of ``zenoh-bridge/README.md`` run whole, each in a scratch directory (with the
  repository's ``target`` and ``zenoh-bridge`` linked in) with free ports in place of 7447 and
  7448: lines ending in ``&`` as background processes that must still run at the block's end
  (and, in a block of servers only, answer discovery), the others to completion with the short
  settings of their ``COMMANDS`` entry.
- ``sh`` blocks: every command line must have an entry in ``COMMANDS`` saying how the test runs
  it (with short settings through the command's own flags) or which part of the suite it is; a
  command without one fails the test, and so does an entry whose command left the docs.
- ``text`` blocks are command synopses: every ``--flag`` they show must be in the ``--help`` of
  that ``vpp`` subcommand.
- ``rust`` blocks are doctests of ``env-core`` (``src/lib.rs`` includes the README).
"""

from __future__ import annotations

import importlib.util
import json
import os
import re
import shlex
import subprocess
import sys
import venv
from pathlib import Path

import pytest

from e2e_support import ROOT, TARGET_WHEELS, blocks, commands, free_port, run

BRIDGE_DOC = "zenoh-bridge/README.md"
DOCS = ["README.md", "py-gym/README.md", "tests/README.md", BRIDGE_DOC]
HAS_SB3 = importlib.util.find_spec("stable_baselines3") is not None


ALL_BLOCKS = [b for doc in DOCS for b in blocks(doc)]
SH_COMMANDS = sorted({c for b in ALL_BLOCKS if b.lang == "sh" for c in commands(b)})


def test_every_block_has_a_runner() -> None:
    langs = {b.lang for b in ALL_BLOCKS}
    assert langs <= {"sh", "python", "text", "rust"}, (
        f"blocks without a runner here (label them sh/python/text/rust): {langs}")
    for doc in DOCS:
        if any(b.lang == "rust" for b in blocks(doc)):
            lib = (ROOT / "env-core/src/lib.rs").read_text()
            up = "../" * 2  # from env-core/src/ to the repository root
            assert f'include_str!("{up}{doc}")' in lib, f"{doc}'s rust blocks are not doctests"


#: The training commands of the README's RL section (results/rl/summary.json's "command"s).
RL_BASELINES = [
    ".venv/bin/python examples/train_ppo.py --task speed --minutes 20 --set \"reward={'fall': 100.0}\" --keep-best "
    "--val-every 8192 --val-seeds 16 --test-seeds 40 --checkpoint-steps 8192 --out runs/speed-v4",
    ".venv/bin/python examples/train_ppo.py --task ip --minutes 15 --val-every 8192 --val-seeds 8 --test-seeds 40 "
    "--checkpoint-steps 8192 --out runs/ip --summary results/rl/summary.json",
    # The committed policies re-scored under the engine as built now (no training).
    ".venv/bin/python examples/train_ppo.py --task speed --init results/rl/speed --score-only --test-seeds 40 "
    "--out runs/speed-rescore --summary results/rl/summary.json",
    ".venv/bin/python examples/train_ppo.py --task ip --init results/rl/ip --score-only --test-seeds 40 "
    "--out runs/ip-rescore --summary results/rl/summary.json",
]

# How the suite runs each documented shell command: ("run", extra args appended, needs) runs the
# command from the repository root with those arguments added (argparse and our scripts take
# the last value of a repeated flag); ("suite", file) says the command is (part of) the test
# suite itself, which CI runs: the test checks that `file` really runs it.
COMMANDS: dict[str, tuple] = {
    "bash scripts/quickstart.sh": ("run", ["--seconds", "10", "--out", "{tmp}/quickstart"], ()),
    "bash scripts/test-all.sh": ("suite", ".ci/run"),
    "scripts/python-env.sh": ("suite", "scripts/test-all.sh"),
    ".venv/bin/python -m pytest -q py-gym/tests": ("suite", "scripts/test-all.sh"),
    ".venv/bin/python -m pytest -q tests": ("suite", "scripts/test-all.sh"),
    "pip install ./py-gym": ("venv", [], ()),
    "bash scripts/build-wheel.sh": ("covered", "tests/test_wheel.py"),
    "pip install target/wheels/vppwalker-*.whl": ("covered", "tests/test_wheel.py"),
    'pip install "$(echo target/wheels/vppwalker-*.whl)[all]"': ("covered", "tests/test_wheel.py"),
    'pip install "./py-gym[sb3]"': ("venv", [], ("sb3",)),
    ".venv/bin/python py-gym/benches/python_step_bench.py": (
        "run", ["--sizes", "1", "2", "--seconds", "0.2", "--reps", "20"], ()),
    ".venv/bin/python examples/train_ppo.py --timesteps 20000": (
        "run", ["--timesteps", "512", "--n-envs", "2", "--val-seeds", "1", "--test-seeds", "2", "--out", "{tmp}/ppo"],
        ("sb3",)),
    # The README's RL baselines: a few hundred steps, one validation and one test episode each.
    **{cmd: ("run", ["--timesteps", "256", "--n-envs", "2", "--val-seeds", "1", "--test-seeds", "1",
                     "--out", "{tmp}/run", "--summary", "{tmp}/summary.json"], ("sb3",))
       for cmd in RL_BASELINES},
    ".venv/bin/python py-gym/benches/pool_bench.py --num-envs 16 --seconds 5 --rounds 3": (
        "run", ["--num-envs", "4", "--seconds", "0.3", "--rounds", "1"], ("sb3",)),
    ".venv/bin/python py-gym/benches/action_sensitivity.py --settle 12 --horizon 20 --seed 0 --out "
    "results/rl/action_sensitivity.md": ("run", ["--quick", "--settle", "0.5", "--horizon", "1",
                                                 "--out", "{tmp}/sensitivity.md"], ()),
    ".venv/bin/python py-gym/benches/reflex_offset_probe.py --env-id VppWalkerIP-v0 --seeds 1 --seconds 7": (
        "run", ["--seconds", "0.5", "--params", "k_p"], ()),
}

# zenoh-bridge/README.md: ("bridge", {flag: value}) runs the command in its block (see the module
# note) with each flag's value replaced (or the flag added; None: a flag without value).
_SHORT_OPTIMIZE = {"--generations": "1", "--lambda": "2", "--seconds": "6", "--quiet": None}
_SERVE = "target/release/vpp-bridge serve"
_OPTIMIZE = "target/release/vpp-bridge optimize"
_EX = "zenoh-bridge/examples/zenoh"
_LOCAL = "tcp/127.0.0.1:7447"
for _cmd, _extra in {
    f"{_SERVE} --envs 16 --name s0 --listen {_LOCAL} &": {},
    f"{_SERVE} --envs 16 --name s1 --listen tcp/127.0.0.1:7448 --action-mode reflex --max-sessions-per-client 2 &": {},
    f"{_SERVE} --name s0 --listen {_LOCAL} &": {},
    f"{_SERVE} --name s1 --listen tcp/127.0.0.1:7448 &": {},
    f"{_OPTIMIZE} --task max_r2 --generations 100 --out runs/ip --connect {_LOCAL} "
    "--connect tcp/127.0.0.1:7448 --expect 2": _SHORT_OPTIMIZE,
    f"target/release/vpp-bridge archive-study runs/ip --out runs/ip_study.csv --connect {_LOCAL} "
    "--connect tcp/127.0.0.1:7448 --expect 2": {"--max-stepdown": "0.01", "--quiet": None},
    f"bash {_EX}/make-test-certs.sh certs": {},
    f"{_SERVE} --config {_EX}/mtls-server.json5 --listen tls/127.0.0.1:7447 --name s0 &": {},
    f"{_OPTIMIZE} --config {_EX}/mtls-client.json5 --connect tls/127.0.0.1:7447 --task max_r2 "
    "--generations 100 --out runs/tls": _SHORT_OPTIMIZE,
    f"{_SERVE} --config {_EX}/acl-server.json5 --listen {_LOCAL} --namespace lab --name s0 &": {},
    f"{_OPTIMIZE} --config {_EX}/acl-client.json5 --connect {_LOCAL} --namespace lab --client alice "
    "--task max_r2 --generations 100 --out runs/lab": _SHORT_OPTIMIZE,
    f"target/release/vpp-bridge router --config {_EX}/router.json5 --listen {_LOCAL} &": {},
    f"{_SERVE} --config {_EX}/via-router.json5 --connect {_LOCAL} --name s0 &": {},
    f"{_SERVE} --config {_EX}/via-router.json5 --connect {_LOCAL} --name s1 &": {},
    f"{_OPTIMIZE} --config {_EX}/via-router.json5 --connect {_LOCAL} --expect 2 --task max_r2 "
    "--generations 100 --out runs/routed": _SHORT_OPTIMIZE,
}.items():
    COMMANDS[_cmd] = ("bridge", _extra, ())


#: The keys of a results/rl/summary.json entry the issue asks for.
SUMMARY_KEYS = ("task", "metric", "lower_is_better", "reflex", "learned", "reflex_falls", "learned_falls", "episodes",
                "command")


def test_rl_summary_has_the_issue_schema_and_documented_commands() -> None:
    entries = json.loads((ROOT / "results/rl/summary.json").read_text())
    assert entries and isinstance(entries, list)
    for e in entries:
        assert set(SUMMARY_KEYS) <= set(e), e
        for part in e["command"].split(" && "):
            # score.json quotes the argv with shlex: compare the parsed arguments.
            argv = shlex.split(part)
            assert any(shlex.split(c)[1:] == argv for c in RL_BASELINES), (part, RL_BASELINES)
        assert (ROOT / "results/rl" / e["task"] / "learning_curve.png").stat().st_size > 0
        assert (ROOT / "results/rl" / e["task"] / "learning_curve.csv").stat().st_size > 0


def test_every_documented_command_has_an_entry_and_every_entry_is_documented() -> None:
    assert set(SH_COMMANDS) - set(COMMANDS) == set(), "add these documented commands to COMMANDS"
    assert set(COMMANDS) - set(SH_COMMANDS) == set(), "these COMMANDS are no longer documented"


def _python_argv(cmd: str) -> list[str]:
    argv = shlex.split(cmd)
    if argv[0] == ".venv/bin/python":
        argv[0] = sys.executable  # the interpreter running the tests, whichever venv it is
    return argv


@pytest.mark.parametrize("cmd", [c for c in SH_COMMANDS if COMMANDS.get(c, ("",))[0] == "suite"])
def test_suite_commands_are_what_ci_runs(cmd: str) -> None:
    _, runner = COMMANDS[cmd]
    text = (ROOT / runner).read_text()
    if cmd.startswith(".venv/bin/python -m pytest"):
        suite = re.search(r"-m pytest (.*)", text)
        assert suite, f"{runner} runs no pytest"
        dirs = [a for a in cmd.split()[3:] if not a.startswith("-")]
        assert all(d in suite.group(1).split() for d in dirs), f"{runner} does not run {cmd}"
    else:
        assert cmd.split()[-1] in text, f"{runner} does not run {cmd}"


@pytest.mark.parametrize("cmd", [c for c in SH_COMMANDS if COMMANDS.get(c, ("",))[0] == "covered"])
def test_covered_commands_are_run_by_their_test(cmd: str) -> None:
    """("covered", test file): that test runs the documented line itself (it reads it from the
    README), because it needs a setting of its own (the wheel's fresh venv without Rust)."""
    test = (ROOT / COMMANDS[cmd][1]).read_text()
    assert "documented_lines(" in test, f"{COMMANDS[cmd][1]} does not run the documented lines"
    prefix = re.search(r'documented_lines\("README.md", "([^"]+)"\)', test)
    assert prefix and cmd.startswith(prefix.group(1)) or "bash scripts/build-wheel.sh" in test, cmd


@pytest.mark.parametrize("cmd", [c for c in SH_COMMANDS if COMMANDS.get(c, ("",))[0] == "run"])
def test_documented_command_runs(cmd: str, tmp_path: Path, vpp: Path) -> None:
    _, extra, needs = COMMANDS[cmd]
    if "sb3" in needs and not HAS_SB3:
        pytest.skip("needs stable-baselines3 (lean venv, VPP_LEAN=1)")
    argv = _python_argv(cmd) + [a.format(tmp=tmp_path) for a in extra]
    env = {**os.environ, "VPP_BIN": str(vpp), "MPLBACKEND": "Agg"}
    # quickstart builds its lean venv with scripts/python-env.sh; point it at the test's venv.
    env.setdefault("VPP_VENV", str(Path(sys.prefix).relative_to(ROOT))
                   if Path(sys.prefix).is_relative_to(ROOT) else sys.prefix)
    done = run(argv, env=env, timeout=900)
    if cmd in RL_BASELINES:
        (entry,) = json.loads((tmp_path / "summary.json").read_text())
        assert set(SUMMARY_KEYS) <= set(entry), entry
        assert entry["episodes"] == 1 and entry["lower_is_better"] is True, entry
    if cmd == "bash scripts/quickstart.sh":
        out = tmp_path / "quickstart"
        for name in ("fig2_default.png", "fig3_default.png", "gait_default.gif", "fig4.png"):
            assert (out / name).stat().st_size > 0, name
        assert "R²" in done.stdout


def _fresh_venv(path: Path) -> Path:
    """A new venv that sees the test venv's packages (a .pth file), so installing the package
    downloads nothing but its build tools; returns its python."""
    venv.create(path, with_pip=True)
    py = path / "bin" / "python"
    site = subprocess.run([py, "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
                          capture_output=True, text=True, check=True).stdout.strip()
    parent = [p for p in sys.path if p.endswith("site-packages")]
    (Path(site) / "_test_parent.pth").write_text("\n".join(parent) + "\n")
    return py


@TARGET_WHEELS
def test_documented_pip_installs_work_in_a_fresh_venv(tmp_path: Path) -> None:
    py = _fresh_venv(tmp_path / "venv")
    installs = [c for c in SH_COMMANDS if COMMANDS.get(c, ("",))[0] == "venv"]
    assert installs
    for cmd in installs:
        if "sb3" in COMMANDS[cmd][2] and not HAS_SB3:
            continue  # the lean venv has no torch to reuse; a real install would fetch 2.8 GB
        argv = [str(py), "-m"] + shlex.split(cmd) + ["--quiet", "--disable-pip-version-check"]
        run(argv, timeout=1200)
    smoke = ("import gymnasium as gym, vppwalker, sys; "
             "assert vppwalker.__file__.startswith(sys.prefix), vppwalker.__file__; "
             "env = gym.make('VppWalker-v0'); env.reset(seed=0); "
             "[env.step(env.action_space.sample() * 0) for _ in range(100)]; "
             "t = vppwalker.simulate(seconds=1.0); print(t.summary['fell'])")
    done = run([py, "-c", smoke], cwd=tmp_path)
    assert done.stdout.strip() == "False"


@pytest.mark.parametrize("doc", [d for d in DOCS if any(b.lang == "python" for b in blocks(d))])
def test_python_blocks_run(doc: str, tmp_path: Path) -> None:
    code = "\n\n".join(b.text for b in blocks(doc) if b.lang == "python")
    if "stable_baselines3" in code and not HAS_SB3:
        pytest.skip("needs stable-baselines3 (lean venv, VPP_LEAN=1)")
    script = tmp_path / "blocks.py"
    script.write_text(code)
    run([sys.executable, script], cwd=tmp_path, env={**os.environ, "MPLBACKEND": "Agg"})


def synopsis_lines() -> list[str]:
    lines, current = [], ""
    for b in ALL_BLOCKS:
        if b.lang != "text":
            continue
        for line in b.text.splitlines():
            body = line.split("#", 1)[0].rstrip()
            if body.startswith("vpp "):
                if current:
                    lines.append(current)
                current = body
            elif body.strip() and current:
                current += " " + body.strip()  # continuation of the command above
        if current:
            lines.append(current)
            current = ""
    return lines


def test_synopses_exist() -> None:
    assert len(synopsis_lines()) >= 6, synopsis_lines()


@pytest.mark.parametrize("line", synopsis_lines())
def test_synopsis_flags_are_in_the_subcommands_help(line: str, vpp: Path) -> None:
    sub = line.split()[1]
    help_text = run([vpp, sub, "--help"]).stdout
    for flag in re.findall(r"--[a-z][a-z0-9-]*", line):
        assert re.search(rf"(?<![a-z-]){re.escape(flag)}(?![a-z-])", help_text), (
            f"`{line}` shows {flag}, which `vpp {sub} --help` does not have")


def _bridge_argv(cmd: str, ports: dict[int, int], binary: Path) -> tuple[list[str], bool]:
    """A documented bridge command as run here: its ports mapped, the built binary, the short
    settings of its ``COMMANDS`` entry; and whether it runs in the background."""
    background = cmd.endswith("&")
    line = cmd.rstrip("& ")
    for documented, port in ports.items():
        line = line.replace(f"127.0.0.1:{documented}", f"127.0.0.1:{port}")
    argv = shlex.split(line)
    if argv[0] == "target/release/vpp-bridge":
        argv[0] = str(binary)
    for flag, value in COMMANDS[cmd][1].items():
        if flag in argv:
            if value is not None:
                argv[argv.index(flag) + 1] = value
        else:
            argv += [flag] if value is None else [flag, value]
    return argv, background


def _flag(argv: list[str], flag: str, default: str) -> str:
    return argv[argv.index(flag) + 1] if flag in argv else default


@pytest.mark.parametrize("line", [b.line for b in blocks(BRIDGE_DOC) if b.lang == "sh"])
def test_bridge_readme_blocks_run(line: int, tmp_path: Path, vpp_bridge: Path) -> None:
    block = next(b for b in blocks(BRIDGE_DOC) if b.line == line)
    for name in ("target", "zenoh-bridge"):
        (tmp_path / name).symlink_to(ROOT / name)
    ports = {7447: free_port(), 7448: free_port()}
    started: list[tuple[list[str], subprocess.Popen[str]]] = []
    foreground = 0
    try:
        for cmd in commands(block):
            assert COMMANDS.get(cmd, ("",))[0] == "bridge", f"{cmd}: not a bridge command entry"
            argv, background = _bridge_argv(cmd, ports, vpp_bridge)
            if background:
                started.append((argv, subprocess.Popen(argv, cwd=tmp_path, stdout=subprocess.DEVNULL,
                                                       stderr=subprocess.PIPE, text=True)))
            else:
                run(argv, cwd=tmp_path, timeout=600)
                foreground += 1
        if not foreground:
            # Servers only: each answers discovery on its endpoint.
            from vppwalker.remote import connect, discover
            for argv, _ in started:
                name, ns = _flag(argv, "--name", "?"), _flag(argv, "--namespace", "default")
                sess = connect([_flag(argv, "--listen", "")])
                try:
                    assert name in discover(sess, ns, timeout=30.0, expect=1), f"{argv}: not discovered"
                finally:
                    sess.close()
        for argv, proc in started:
            assert proc.poll() is None, f"{argv} exited {proc.returncode}: {proc.stderr.read() if proc.stderr else ''}"
    finally:
        for _, proc in started:
            proc.kill()
            proc.wait(timeout=10)
