"""The README's commands run as written.

Every fenced shell block of README.md (```sh, ```bash, ```shell, ```console) is run, in
the README's order, in ONE fresh copy of the repository's tracked files (the README's
commands are typed at the repository root), so a file one block writes (``move.csv``)
feeds the next. ``armlab``, ``python3`` and ``python`` are this test's Python (armlab
from this checkout's ``src``), as ``.venv/bin`` is for a user who followed the Quick start
and activated it. ``$ARMLAB_FIRMWARE`` points at the copy's ``firmware/``, so the copy's
``make -C firmware`` builds what ``armlab sim-bus --board firmware`` runs. The rules:

- A line marked ``needs hardware`` (in its comment) is skipped: it talks to a real arm.
- The Quick start's block is not run here: tests/test_quick_start.py runs its first
  command and its second is the suite this test is part of.
- ``armlab gui`` and ``armlab sim-bus`` serve until stopped: each is started, must print
  its ready line (its URL: ``/dev/pts/N``, ``socket://127.0.0.1:PORT``,
  ``http://127.0.0.1:PORT``, and what the line's comment says it prints), keeps running
  for the rest of its block (whose lines may use it) and is stopped with Ctrl-C at the
  block's end. A TCP or HTTP port it names is replaced by a free one throughout the block
  (tests run beside other programs); ``armlab gui`` also gets ``--no-browser``.
- ``/dev/pts/N`` in a later line of the block is the pty the last server printed.
- ``armlab jog`` reads keys from a terminal: it runs on a pseudo-terminal, gets its quit
  key ``q`` once it has printed a line, and must exit 0.
- Every other line must exit 0. A failure names the block, the line and its output.
- A here-document (``cat > f <<'EOF'`` to ``EOF``) is one command; in a ```console
  block only the lines after a ``$ `` prompt are commands (the rest is their output).
- A line that needs a firmware toolchain missing here (make, gcc, avr-gcc, simavr's
  headers) is skipped and the block is reported as skipped naming the tool, except under
  CI (``CI=true``: ``.ci/run`` installs them), where that is a failure.
"""

from __future__ import annotations

import os
import queue
import re
import select
import shlex
import shutil
import signal
import socket
import subprocess
import sys
import threading
import time
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path

import pytest

from armlab_testutils import STARTUP, scaled
from firmware_testutils import missing_tools, under_ci

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"
SHELLS = ("sh", "bash", "shell", "console")
HARDWARE = "needs hardware"
SERVER = re.compile(r"armlab (gui|sim-bus)\b")
#: commands that read keys from a terminal, and the key that quits each
INTERACTIVE = {"armlab jog": b"q"}
LINE_TIME = scaled(900.0)          # s: hang guard of one line (a fuzz, a million samples)
BUILD_TIME = scaled(900.0)         # s: a server that builds its board with make first
STOP_TIME = scaled(30.0)           # s: a server stopping after Ctrl-C
#: a URL a server line's comment says it prints (N: any number)
CLAIM = re.compile(r"/dev/pts/N|socket://[\w.:\[\]]+|http://[\w.:\[\]]+")


# ------------------------------------------------------------------ the README's blocks


@dataclass(frozen=True)
class Line:
    number: int        # in README.md
    text: str          # the command as written (continuations joined)

    @property
    def head(self) -> str:
        """Its first line (a here-document's body follows it)."""
        return self.text.split("\n", 1)[0]


@dataclass(frozen=True)
class Block:
    heading: str
    number: int        # README line of the opening fence
    lines: tuple[Line, ...]

    @property
    def name(self) -> str:
        return f"line {self.number} ({self.heading})"


def shell_blocks(text: str) -> list[Block]:
    """The fenced shell blocks of a Markdown text, each under its last heading, with
    their command lines (:func:`commands`)."""
    blocks: list[Block] = []
    heading, fence, body = "", None, list[tuple[int, str]]()
    for number, raw in enumerate(text.splitlines(), 1):
        if fence is None:
            if raw.startswith("#"):
                heading = raw.lstrip("#").strip()
            elif raw.startswith("```"):
                fence, body = (raw[3:].strip() or "-", number), []
        elif raw.startswith("```"):
            if fence[0] in SHELLS:
                blocks.append(Block(heading, fence[1],
                                    tuple(commands(body, fence[0] == "console"))))
            fence = None
        else:
            body.append((number, raw))
    return blocks


HEREDOC = re.compile(r"<<-?\s*(['\"]?)(\w+)\1")


def commands(body: list[tuple[int, str]], console: bool = False) -> Iterator[Line]:
    """A block's commands: blank and comment-only lines dropped, backslash continuations
    joined, a here-document kept whole; in a console, the lines after a ``$ `` prompt
    (the others are what they print)."""
    rows = iter(body)
    for number, raw in rows:
        if console and not raw.startswith("$ "):
            continue
        text = raw.strip().removeprefix("$ ")
        while text.endswith("\\"):
            text = text[:-1].rstrip() + " " + next(rows, (0, ""))[1].strip()
        here = HEREDOC.search(text.split(" #", 1)[0])
        if here:
            for _, more in rows:
                text += "\n" + more
                if more.strip() == here.group(2):
                    break
        if text and not text.startswith("#"):
            yield Line(number, text)


def comment(text: str) -> str:
    """The line's comment, as the shell reads it: after a ``#`` that starts a word
    outside quotes; '' without one."""
    quote = ""
    text = text.split("\n", 1)[0]            # a here-document's body is no comment
    for at, char in enumerate(text):
        if quote:
            quote = "" if char == quote else quote
        elif char in "'\"":
            quote = char
        elif char == "#" and (at == 0 or text[at - 1].isspace()):
            return text[at + 1:].strip()
    return ""


def blocks_to_run() -> list[Block]:
    return [b for b in shell_blocks(README.read_text()) if b.heading != "Quick start"]


# ------------------------------------------------------------------ the bench it runs on


@dataclass
class Bench:
    """The fresh copy the README's commands run in, and their environment."""

    work: Path
    env: dict[str, str]
    missing: list[str] = field(default_factory=list)   # firmware tools absent here


def _shim(directory: Path, name: str, *argv: str) -> None:
    path = directory / name
    path.write_text("#!/bin/sh\nexec " + " ".join(shlex.quote(a) for a in argv) + ' "$@"\n')
    path.chmod(0o755)


#: what a copy without git leaves out: what the checkout made, not what it holds
UNTRACKED = shutil.ignore_patterns(".git", ".venv", "build", "__pycache__", "*.nbi", "*.nbc",
                                   "*.egg-info", ".*_cache", "screenshots")


def copy_repository(work: Path) -> None:
    """The repository's tracked files (as they are in the work tree) into ``work``."""
    listed = subprocess.run(["git", "-C", str(ROOT), "ls-files", "-z"], capture_output=True,
                            check=False, timeout=scaled(60))
    if listed.returncode != 0:            # not a git checkout here: all but what it made
        shutil.copytree(ROOT, work, ignore=UNTRACKED)
        return
    for name in filter(None, listed.stdout.decode().split("\0")):
        if (ROOT / name).is_file():
            (work / name).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy(ROOT / name, work / name)


@pytest.fixture(scope="module")
def bench(tmp_path_factory: pytest.TempPathFactory) -> Bench:
    work = tmp_path_factory.mktemp("readme") / "armlab"
    copy_repository(work)
    shims = tmp_path_factory.mktemp("bin")
    _shim(shims, "armlab", sys.executable, "-m", "armlab")
    for name in ("python3", "python"):
        _shim(shims, name, sys.executable)
    env = {**os.environ, "PATH": f"{shims}{os.pathsep}{os.environ['PATH']}",
           "PYTHONPATH": os.pathsep.join(filter(None, [str(ROOT / "src"),
                                                       os.environ.get("PYTHONPATH")])),
           "ARMLAB_FIRMWARE": str(work / "firmware"), "MPLBACKEND": "Agg"}
    return Bench(work, env)


# ------------------------------------------------------------------ servers


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


@dataclass
class Server:
    line: Line
    proc: subprocess.Popen[str]
    said: queue.Queue[str | None]
    errors: Path                   # its stderr
    lines: list[str] = field(default_factory=list)

    def first_line(self, timeout: float) -> str | None:
        """The first line it prints on stdout (hang guard: timeout), None if it ended."""
        try:
            line = self.said.get(timeout=timeout)
        except queue.Empty:
            return None
        if line is not None:
            self.lines.append(line)
        return line

    def stop(self) -> str:
        """Ctrl-C it (its whole process group): '' or why that went wrong."""
        if self.proc.poll() is not None:
            return f"it ended (exit {self.proc.returncode}) before its block did"
        os.killpg(self.proc.pid, signal.SIGINT)
        try:
            self.proc.wait(timeout=STOP_TIME)
        except subprocess.TimeoutExpired:
            os.killpg(self.proc.pid, signal.SIGKILL)
            self.proc.wait(timeout=STOP_TIME)
            return "it did not stop on Ctrl-C"
        return ""

    def output(self) -> str:
        """What it printed: stdout, then stderr."""
        while self.first_line(STOP_TIME) is not None:
            pass
        return "\n".join([*self.lines, self.errors.read_text()])


def start_server(bench: Bench, line: Line, command: str) -> Server:
    errors = bench.work.parent / f"server-{line.number}.stderr"
    with errors.open("w") as sink:
        proc = subprocess.Popen(["bash", "-c", f"exec {command}"], cwd=bench.work,
                                env=bench.env, stdout=subprocess.PIPE, stderr=sink, text=True,
                                stdin=subprocess.DEVNULL, start_new_session=True)
    said: queue.Queue[str | None] = queue.Queue()

    def pump() -> None:
        assert proc.stdout is not None
        for text in proc.stdout:
            said.put(text.rstrip("\n"))
        said.put(None)

    threading.Thread(target=pump, daemon=True).start()
    return Server(line, proc, said, errors)


def ready_pattern(command: str) -> str:
    """The regular expression a server's ready line matches, from its command (with
    ``--json``, a JSON object whose ``url`` is it)."""
    if command.startswith("armlab gui"):
        port = re.search(r"--http-port (\d+)", command)
        return rf".*http://127\.0\.0\.1:{port.group(1) if port else '8080'}\b.*"
    tcp = re.search(r"--tcp (\d+)", command)
    url = rf"socket://127\.0\.0\.1:{tcp.group(1)}" if tcp else r"/dev/pts/\d+"
    return rf'\{{.*"url": "{url}".*\}}' if "--json" in command.split("#", 1)[0] else url


def claimed_pattern(claim: str) -> str:
    return ".*" + re.escape(claim).replace("N", r"\d+") + ".*"


def with_free_ports(lines: list[str], at: int) -> None:
    """Give the server at ``lines[at]`` a free port, the same in the lines after it."""
    command = lines[at]
    named = re.search(r"--(?:tcp|http-port) (\d+)", command)
    if named is None and command.startswith("armlab gui"):
        lines[at] = command.replace("armlab gui", f"armlab gui --http-port {free_port()}", 1)
    elif named is not None and named.group(1) != "0":
        port = named.group(1)
        new = str(free_port())
        for i in range(at, len(lines)):
            lines[i] = re.sub(rf"(?<=--tcp ){port}\b|(?<=--http-port ){port}\b"
                              rf"|(?<=:){port}\b", new, lines[i])
    if lines[at].startswith("armlab gui") and "--no-browser" not in lines[at]:
        lines[at] = lines[at].replace("armlab gui", "armlab gui --no-browser", 1)


# ------------------------------------------------------------------ running a block


def needed_tools(command: str) -> list[str]:
    """The firmware tools a line needs that this machine lacks."""
    targets: list[str] = []
    if command.startswith("make -C firmware"):
        words = command.split("#", 1)[0].split()[3:]
        targets = [w for w in words if not w.startswith("-")] or ["all"]
    board = re.search(r"--board (firmware|simavr)\b", command)
    if board:
        targets = ["host"] if board.group(1) == "firmware" else ["avr", "harness"]
    return sorted({tool for target in targets for tool in missing_tools(target)})


def report(block: Block, line: Line, what: str, output: str) -> str:
    return (f"README.md {block.name}, line {line.number}:\n    {line.text}\n{what}\n"
            + "\n".join("    | " + s for s in output.rstrip().splitlines()[-40:]))


def run_block(bench: Bench, block: Block) -> tuple[list[str], list[str]]:
    """Run a block's lines in order; (failures, tools missing here)."""
    commands = [line.text for line in block.lines]
    failures: list[str] = []
    missing: list[str] = []
    servers: list[Server] = []
    pty: str | None = None
    try:
        for i, line in enumerate(block.lines):
            if HARDWARE in comment(line.text):
                continue
            lacking = needed_tools(commands[i])
            if lacking:
                missing += lacking
                continue
            if SERVER.match(commands[i]):
                with_free_ports(commands, i)
                server, failure = _serve(bench, block, line, commands[i])
                if server is not None:
                    servers.append(server)
                    printed = re.search(r"/dev/pts/\d+", server.lines[0])
                    pty = printed.group() if printed else pty
                failures += failure
                continue
            command = commands[i]
            if "/dev/pts/N" in command:
                if pty is None:
                    failures.append(report(block, line, "no server printed a pty before it",
                                           ""))
                    continue
                command = command.replace("/dev/pts/N", pty)
            quits = next((k for c, k in INTERACTIVE.items() if command.startswith(c)), None)
            failures += (_run(bench, block, line, command) if quits is None else
                         _run_on_terminal(bench, block, line, command, quits))
    finally:
        for server in servers:
            why = server.stop()
            if why:
                failures.append(report(block, server.line, why, server.output()))
    return failures, missing


def _serve(bench: Bench, block: Block, line: Line, command: str
           ) -> tuple[Server | None, list[str]]:
    """Start a server line and check its ready line: (the server, failures)."""
    server = start_server(bench, line, command)
    guard = BUILD_TIME if "--board" in command else 3 * STARTUP    # kernels compile first
    first = server.first_line(guard)
    expected = [ready_pattern(command)] + [claimed_pattern(c)
                                           for c in CLAIM.findall(comment(command))]
    if first is not None and all(re.fullmatch(p, first) for p in expected):
        return server, []
    server.stop()
    what = ("it printed no line" if first is None else
            f"its first line is not its ready line ({' and '.join(expected)})")
    return None, [report(block, line, f"as `{command}`: {what}", server.output())]


def _run(bench: Bench, block: Block, line: Line, command: str) -> list[str]:
    try:
        done = subprocess.run(["bash", "-o", "pipefail", "-c", command], cwd=bench.work,
                              env=bench.env, capture_output=True, text=True,
                              timeout=LINE_TIME, check=False, stdin=subprocess.DEVNULL)
    except subprocess.TimeoutExpired as exc:
        return [report(block, line, f"as `{command}`: still running after {exc.timeout:.0f} s",
                       "")]
    if done.returncode == 0:
        return []
    return [report(block, line, f"as `{command}`: exit {done.returncode}",
                   done.stdout + done.stderr)]


def _run_on_terminal(bench: Bench, block: Block, line: Line, command: str, quits: bytes
                     ) -> list[str]:
    """An interactive line on a pseudo-terminal: its quit key, sent again each second
    once it has printed a line (until then it may not be reading), must end it, exit 0."""
    master, slave = os.openpty()
    proc = subprocess.Popen(["bash", "-c", f"exec {command}"], cwd=bench.work, env=bench.env,
                            stdin=slave, stdout=slave, stderr=slave, start_new_session=True)
    os.close(slave)
    said = bytearray()
    deadline = time.monotonic() + 3 * STARTUP
    sent = 0.0
    try:
        while time.monotonic() < deadline:
            if b"\n" in said and time.monotonic() - sent > 1.0:
                os.write(master, quits)
                sent = time.monotonic()
            if select.select([master], [], [], 0.1)[0]:
                try:
                    data = os.read(master, 4096)
                except OSError:              # EIO: every end of its terminal closed
                    data = b""
                if not data:
                    break
                said += data
        code = proc.wait(timeout=STOP_TIME) if proc.poll() is None else proc.returncode
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        code = proc.wait(timeout=STOP_TIME)
    finally:
        os.close(master)
    if code == 0:
        return []
    return [report(block, line, f"as `{command}` on a terminal, quit with {quits!r}: exit "
                   f"{code}", said.decode(errors="replace"))]


BLOCKS = blocks_to_run()


@pytest.mark.slow                  # runs every command of the README, servers included
@pytest.mark.parametrize("block", BLOCKS, ids=[f"L{b.number}" for b in BLOCKS])
def test_the_readme_block_runs_as_written(bench: Bench, block: Block) -> None:
    failures, missing = run_block(bench, block)
    assert not failures, "\n\n".join(failures)
    if missing:
        notice = (f"README.md {block.name}: lines skipped, they need "
                  f"{', '.join(sorted(set(missing)))}, not installed here")
        if under_ci():
            pytest.fail(f"{notice} (CI=true: .ci/run installs it)")
        pytest.skip(notice)


# ------------------------------------------------------------------ the rules themselves


SAMPLE = """\
# Quick start
```sh
pip install nothing
```
## Bus
```sh
armlab move puma --bus /dev/ttyUSB0   # the real arm (needs hardware)
armlab sim-bus scara --tcp 9000       # socket://127.0.0.1:9000
armlab bus read socket://127.0.0.1:9000 1 \\
    present_position
# a note

```
```python
print("not a shell block")
```
```console
$ armlab info puma
puma: 6 joints
$ cat > arm.toml <<'EOF'   # a file
# not a comment line of the block
name = "x"
EOF
$ armlab info arm.toml
```
"""


def test_the_blocks_are_read_as_the_rules_say() -> None:
    quick, bus, console = shell_blocks(SAMPLE)
    assert quick.heading == "Quick start" and bus.heading == "Bus"
    assert [line.number for line in bus.lines] == [7, 8, 9]
    assert bus.lines[2].text == "armlab bus read socket://127.0.0.1:9000 1 present_position"
    assert [line.head for line in console.lines] == [
        "armlab info puma", "cat > arm.toml <<'EOF'   # a file", "armlab info arm.toml"]
    assert console.lines[1].text.splitlines()[1:] == [
        "# not a comment line of the block", 'name = "x"', "EOF"]
    assert comment(console.lines[1].text) == "a file"
    assert HARDWARE in comment(bus.lines[0].text)
    assert comment("armlab info puma") == "" and comment("echo '#no' # yes") == "yes"
    assert [SERVER.match(line.text) is not None for line in bus.lines] == [False, True, False]


def test_a_server_gets_a_free_port_in_its_block() -> None:
    lines = ["armlab sim-bus scara --tcp 9000", "armlab bus read socket://127.0.0.1:9000 1 x",
             "armlab gui scara"]
    with_free_ports(lines, 0)
    with_free_ports(lines, 2)
    port = re.search(r"--tcp (\d+)", lines[0]).group(1)         # type: ignore[union-attr]
    assert port != "9000" and lines[1] == f"armlab bus read socket://127.0.0.1:{port} 1 x"
    assert re.fullmatch(r"armlab gui --no-browser --http-port \d+ scara", lines[2])
    assert re.fullmatch(ready_pattern(lines[0]), f"socket://127.0.0.1:{port}")
    assert re.fullmatch(claimed_pattern("/dev/pts/N"), "/dev/pts/7")
    assert not re.fullmatch(ready_pattern("armlab sim-bus puma --pty"), "armlab: error")
    assert re.fullmatch(ready_pattern("armlab sim-bus puma --json"),
                        '{"robot": "puma", "transport": "pty", "url": "/dev/pts/3"}')


def _lines(blocks: list[Block]) -> Iterator[Line]:
    for block in blocks:
        yield from block.lines


def test_the_readme_marks_its_hardware_lines_and_only_them() -> None:
    """A line that opens a real device (/dev/ttyUSB*, COMn) is marked, and a marked line
    opens one: the mark never hides a line that could run here."""
    real = re.compile(r"/dev/tty(USB|ACM|S)\d|\bCOM\d")
    lines = list(_lines(BLOCKS))
    marked = [HARDWARE in comment(line.text) for line in lines]
    opens = [real.search(line.head.split("#", 1)[0]) is not None for line in lines]
    assert [line.text for line, m, o in zip(lines, marked, opens, strict=True) if m != o] == []
    assert any(marked)
