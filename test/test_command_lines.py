"""Bad command lines, across every executable: each ends with one line saying what is wrong.

Each case must exit with status 2 (1 when an input file is missing), print exactly one line on
stderr that names what is wrong, and never a traceback; nothing may be left half written.

The first case of each executable runs the installed executable as its own process, as a user
would. The others call its console-script entry point in this process, exactly as the installed
script does (``sys.argv`` set, ``main()`` called, its status or ``SystemExit`` taken), with the
file descriptors 1 and 2 captured, so that what C code prints counts too. The mock driver's
cases all run as processes: its entry point re-executes itself and forks its real-time loop.
"""

from __future__ import annotations

import importlib
import os
import re
import signal
import subprocess
import sys
from pathlib import Path

import pytest
from std_msgs.msg import String

from suture_planner.apps.trials.bag_writer import BagWriter
from test.conftest import installed_executable

BAD_YAML = "tissue_angle: [1, 2\n"
PARAMS_NOT_A_MAPPING = "- just\n- a list\n"
BAD_CSV = "name,shape\nX,not-a-shape,1,2,3\n"
MISSING = "missing_input"  # a file that does not exist
NOT_A_DIR = "a_file/out"  # a path under a regular file: it can be written by nobody, root too
OUT_TIMEOUT_S = 60


def case(executable: str, *args: str, status: int = 2, names: str = "") -> pytest.param:
    """One bad invocation; ``names`` must appear in the single error line."""
    return pytest.param(executable, list(args), status, names,
                        id=f"{executable} {' '.join(args)}"[:90])


CORPUS = [
    # suture-plan
    case("suture-plan", "--bogus", names="--bogus"),
    case("suture-plan", "--entry-exit-distance", "abc", names="--entry-exit-distance"),
    case("suture-plan", "--wound-width", "-1", names="wound_width"),
    case("suture-plan", "--tissue-angle-deg", "400", names="tissue_angle"),
    case("suture-plan", "--entry-angle-weight", "nan", names="entry_angle"),
    case("suture-plan", "--diameter-min", "50", "--diameter-max", "20", names="diameter_max"),
    case("suture-plan", "--mode", "diagonal", names="--mode"),
    case("suture-plan", "--needle", "NO-SUCH-NEEDLE", names="NO-SUCH-NEEDLE"),
    case("suture-plan", "--plot", "missing_dir/x.png", names="missing_dir"),
    case("suture-plan", "--plot", f"{NOT_A_DIR}.png", names="a_file"),
    case("suture-plan", "--plot", "stitch.txt", names="stitch.txt"),
    case("suture-plan", "--config", MISSING, status=1, names=MISSING),
    case("suture-plan", "--config", "bad.yaml", names="bad.yaml"),
    case("suture-plan", "--config", "list.yaml", names="list.yaml"),
    case("suture-plan", "--config", "unknown_key.yaml", names="no_such_option"),
    case("suture-plan", "--catalog", "bad.csv", names="bad.csv"),
    case("suture-plan", "--catalog", f"{MISSING}.csv", status=1, names=f"{MISSING}.csv"),
    case("suture-plan", "--cloud", f"{MISSING}.ply", status=1, names=f"{MISSING}.ply"),
    # suture-wound
    case("suture-wound", "--cloud", "w.ply", "--bogus", names="--bogus"),
    case("suture-wound", names="--cloud"),
    case("suture-wound", "--cloud", f"{MISSING}.ply", status=1, names=f"{MISSING}.ply"),
    case("suture-wound", "--cloud", "a_file", names="not a cloud file"),
    case("suture-wound", "--cloud", "bad.yaml", names="bad.yaml"),
    # suture-phantom
    case("suture-phantom", "--out", "w.ply", "--bogus", names="--bogus"),
    case("suture-phantom", names="--out"),
    case("suture-phantom", "--out", "cloud.txt", names="cloud.txt"),
    case("suture-phantom", "--out", "missing_dir/w.ply", names="missing_dir"),
    case("suture-phantom", "--out", "w.ply", "--tissue-angle-deg", "200", names="tissue_angle"),
    # suture-catalog
    case("suture-catalog", names="command"),
    case("suture-catalog", "check", "--bogus", names="--bogus"),
    case("suture-catalog", "check", "bad.csv", names="bad.csv"),
    case("suture-catalog", "check", f"{MISSING}.csv", status=1, names=f"{MISSING}.csv"),
    # suture-map
    case("suture-map", "--bogus", names="--bogus"),
    case("suture-map", "--wound-width", "abc", names="--wound-width"),
    case("suture-map", "--out", "missing_dir/m.png", names="missing_dir"),
    case("suture-map", "--out", "map.txt", names="map.txt"),
    case("suture-map", "--catalog", f"{MISSING}.csv", status=1, names=f"{MISSING}.csv"),
    # suture_console: everything it can check is checked before it waits for a planner
    case("suture_console", "--bogus", names="--bogus"),
    case("suture_console", "--timeout", "abc", names="--timeout"),
    case("suture_console", "--timeout", "-1", names="--timeout"),
    case("suture_console", "--wound-pose", "1", "2", "3", names="--wound-pose"),
    case("suture_console", "--wound-pose", "0", "0", "0", "0", "0", "0", "0",
         names="wound_pose"),
    case("suture_console", "--tissue-angle", "inf", names="tissue_angle"),
    case("suture_console", "--save", "missing_dir/plan.yaml", names="missing_dir"),
    case("suture_console", "--save", f"{NOT_A_DIR}.yaml", names="a_file"),
    case("suture_console", "--save", "plan.txt", names="plan.txt"),
    case("suture_console", "--save", "existing.yaml", names="existing.yaml"),
    case("suture_console", "--config", "bad.yaml", names="bad.yaml"),
    case("suture_console", "--config", MISSING, status=1, names=MISSING),
    # the nodes
    case("planner_node", "--bogus", names="--bogus"),
    case("planner_node", "--ros-args", "-p", "search.diameter_min:=-1.0",
         names="search.diameter_min"),
    case("planner_node", "--ros-args", "-p", "catalog_file:=missing.csv", status=1,
         names="missing.csv"),
    case("planner_node", "--ros-args", "-p", "catalog_file:=bad.csv", names="bad.csv"),
    case("planner_node", "--ros-args", "--params-file", "bad.yaml", names="bad.yaml"),
    case("planner_node", "--ros-args", "--params-file", f"{MISSING}.yaml", status=1,
         names=f"{MISSING}.yaml"),
    case("raven_ik_node", "--bogus", names="--bogus"),
    case("raven_ik_node", "--ros-args", "--params-file", "params_list.yaml",
         names="params_list.yaml"),
    case("mock_raven_node", "--bogus", names="--bogus"),
    case("mock_raven_node", "--ros-args", "--params-file", "bad.yaml", names="bad.yaml"),
    case("suture_bringup", "--bogus", names="--bogus"),
    case("suture_bringup", "--separate", "extra", names="extra"),
    # the trial tools
    case("suture_trials", "--trials", "0", names="--trials"),
    case("suture_trials", "--trials", "many", names="--trials"),
    case("suture_trials", "--seed", "-3", names="--seed"),
    case("suture_trials", "--storage", "zip", names="--storage"),
    case("suture_trials", "--offset-scale", "-1", names="--offset-scale"),
    case("suture_trials", "--angular-speed-deg", "0", names="--angular-speed-deg"),
    case("suture_trials", "--out", "existing_dir", names="existing_dir"),
    case("suture_trials", "--out", NOT_A_DIR, names="a_file"),
    case("suture_recorder", "--bogus", names="--bogus"),
    case("suture_recorder", "-o", "rec", names="--all"),
    case("suture_recorder", "-a", "-o", "existing_dir", names="existing_dir"),
    case("suture_recorder", "-a", "-o", NOT_A_DIR, names="a_file"),
    case("suture_recorder", "-a", "-o", "rec", "--discovery-period", "0",
         names="--discovery-period"),
    case("suture_recorder", "-a", "-o", "rec", "--flush-interval", "soon",
         names="--flush-interval"),
    case("suture_recorder", "-a", "-s", "zip", names="--storage"),
    case("suture_replay", MISSING, status=1, names=MISSING),
    case("suture_replay", "a_file", names="a_file"),
    case("suture_replay", "empty_dir", names="empty_dir"),
    case("suture_replay", "bag", "--rate", "0", names="--rate"),
    case("suture_replay", "bag", "--rate", "-2", names="--rate"),
    case("suture_replay", "bag", "--topics", "/no_such_topic", names="/no_such_topic"),
    case("suture_replay", "bag", "--delay", "-1", names="--delay"),
    case("suture_analyze", "bag", names="--out"),
    case("suture_analyze", MISSING, "--out", "analysis", status=1, names=MISSING),
    case("suture_analyze", "empty_dir", "--out", "analysis", names="empty_dir"),
    case("suture_analyze", "bag", "--out", "a_file", names="a_file"),
    case("suture_analyze", "bag", f"{MISSING}.mcap", "--out", "analysis", status=1,
         names=f"{MISSING}.mcap"),
    case("suture_analyze", "a_file", "--out", "analysis", names="a_file"),
]


@pytest.fixture(scope="module")
def workdir(tmp_path_factory) -> Path:
    """A directory with the files the corpus names (all relative to it)."""
    root = tmp_path_factory.mktemp("command_lines")
    (root / "bad.yaml").write_text(BAD_YAML)
    (root / "list.yaml").write_text(PARAMS_NOT_A_MAPPING)
    (root / "params_list.yaml").write_text(PARAMS_NOT_A_MAPPING)
    (root / "unknown_key.yaml").write_text("no_such_option: 3\n")
    (root / "bad.csv").write_text(BAD_CSV)
    (root / "existing.yaml").write_text("keep: me\n")
    (root / "a_file").write_text("not a directory, not a bag\n")
    (root / "existing_dir").mkdir()
    (root / "empty_dir").mkdir()
    with BagWriter(root / "bag") as bag:  # a bag without trials: one chatter message
        bag.write("/chatter", String(data="hello"), 1)
    return root


ENTRY_POINTS = dict(re.findall(r'"([\w-]+) = ([\w.]+:\w+)"',
                               (Path(__file__).parents[1] / "setup.py").read_text()))
ONLY_AS_PROCESS = {"mock_raven_node"}


def as_process(executable: str, args: list[str]) -> bool:
    """Whether this case runs as its own process: the first case of each executable."""
    first = next(param for param in CORPUS if param.values[0] == executable)
    return executable in ONLY_AS_PROCESS or first.values[1] == args


def test_the_corpus_covers_every_executable():
    """Every console script the package installs (setup.py) has bad invocations here."""
    assert len(ENTRY_POINTS) >= 10
    assert {param.values[0] for param in CORPUS} == set(ENTRY_POINTS)
    assert len(CORPUS) >= 40


def run_as_process(executable: str, args: list[str], cwd: Path) -> tuple[int, str, str]:
    result = subprocess.run([str(installed_executable(executable)), *args], cwd=cwd,
                            capture_output=True, text=True, timeout=OUT_TIMEOUT_S,
                            env=os.environ.copy())
    return result.returncode, result.stdout, result.stderr


def run_in_process(executable: str, args: list[str], monkeypatch, capfd) -> tuple[int, str, str]:
    """The console script's own steps: sys.argv, main(), its return value or SystemExit; the
    signal handlers a node's main installs are put back afterwards."""
    import rclpy

    module_name, function = ENTRY_POINTS[executable].split(":")
    main = getattr(importlib.import_module(module_name), function)
    monkeypatch.setattr(sys, "argv", [str(installed_executable(executable)), *args])
    handlers = {signum: signal.getsignal(signum) for signum in (signal.SIGINT, signal.SIGTERM)}
    try:
        status = main()
    except SystemExit as exit_:
        status = exit_.code
    finally:
        for signum, handler in handlers.items():
            signal.signal(signum, handler)
    out, err = capfd.readouterr()
    assert not rclpy.ok(), f"{executable} left rclpy initialised"
    return (0 if status is None else status), out, err


@pytest.mark.parametrize(("executable", "args", "status", "names"), CORPUS)
def test_a_bad_command_line_ends_with_one_line_naming_the_problem(
        workdir, executable, args, status, names, monkeypatch, capfd):
    before = sorted(p.name for p in workdir.iterdir())
    if as_process(executable, args):
        returncode, stdout, stderr = run_as_process(executable, args, workdir)
    else:
        monkeypatch.chdir(workdir)
        returncode, stdout, stderr = run_in_process(executable, args, monkeypatch, capfd)
    lines = [line for line in stderr.splitlines() if line.strip()]
    assert "Traceback" not in stderr + stdout, stderr
    assert returncode == status, (returncode, stderr)
    assert len(lines) == 1, stderr
    assert names in lines[0], lines[0]
    assert lines[0].startswith(f"{executable}: "), lines[0]
    assert sorted(p.name for p in workdir.iterdir()) == before, "it left files behind"
