"""The rowpilot command when things go wrong around it: a reader that closes the pipe early, a
--db folder that cannot be written, a token file others can read, a broken survey file. Each
ends with one line (or, for a closed pipe, none) and never a traceback. The installed entry
point, as users run it."""

from __future__ import annotations

import contextlib
import json
import os
import shutil
import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import httpx
import pytest

from .conftest import EXAMPLE

ROWPILOT = Path(sys.executable).with_name("rowpilot")
REPO = Path(__file__).resolve().parents[1]
#: A shell's status for a process that met a closed pipe (128 + SIGPIPE).
SIGPIPE_STATUS = 128 + signal.SIGPIPE


def run(*args: str, timeout: float = 60) -> subprocess.CompletedProcess[str]:
    return subprocess.run([str(ROWPILOT), *args], capture_output=True, text=True, timeout=timeout)


# --- a closed pipe ----------------------------------------------------------------------------


@pytest.mark.parametrize(
    "args",
    [
        ("field", "check", str(EXAMPLE), "--json"),
        ("field", "check", str(EXAMPLE)),
        ("openapi",),  # one write larger than the buffer
        ("gnss", "read", "/dev/null", "--json"),
    ],
    ids=lambda a: " ".join(a[:2]),
)
def test_a_reader_that_closes_the_pipe_first_ends_it_quietly(args):
    proc = subprocess.Popen([str(ROWPILOT), *args], stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    assert proc.stdout is not None and proc.stderr is not None
    proc.stdout.close()  # before the command writes anything
    err = proc.stderr.read().decode()
    status = proc.wait(timeout=60)
    assert err == "", err
    assert status in (0, SIGPIPE_STATUS)


def test_field_check_json_into_head_prints_no_error():
    # The pipeline of the report: `rowpilot field check … --json | head -c 10`.
    res = subprocess.run(
        [
            "bash",
            "-c",
            '"$0" field check "$1" --json | head -c 10; exit "${PIPESTATUS[0]}"',
            str(ROWPILOT),
            str(EXAMPLE),
        ],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert res.stdout == '{\n  "name"'
    assert res.stderr == ""
    assert res.returncode in (0, SIGPIPE_STATUS)


# --- an unwritable --db folder ----------------------------------------------------------------


def _serve_args(db: Path, tmp_path: Path, *extra: str) -> list[str]:
    return [
        "serve",
        "--port",
        str(_free_port()),
        "--viewer-port",
        "0",
        "--db",
        str(db),
        "--fields",
        str(REPO / "fields"),
        "--surveys",
        str(tmp_path / "surveys"),
        *extra,
    ]


def _free_port() -> int:
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _one_error_line(res: subprocess.CompletedProcess[str]) -> str:
    assert res.returncode != 0
    assert "Traceback" not in res.stderr, res.stderr
    lines = [ln for ln in res.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith("error: "), res.stderr
    assert "Rowpilot on http" not in res.stdout
    return lines[0]


def test_serve_with_a_db_whose_folder_is_a_file(tmp_path):
    blocker = tmp_path / "plain-file"
    blocker.write_text("in the way\n")
    db = blocker / "runs.sqlite"
    line = _one_error_line(run(*_serve_args(db, tmp_path)))
    assert line == f"error: --db {db}: {blocker} is not a folder"


def test_serve_with_a_db_folder_that_cannot_be_created(tmp_path):
    blocker = tmp_path / "plain-file"
    blocker.write_text("in the way\n")
    db = blocker / "deeper" / "runs.sqlite"
    line = _one_error_line(run(*_serve_args(db, tmp_path, "--token", "t")))
    assert (
        line == f"error: --db {db}: cannot create the folder {blocker / 'deeper'}: Not a directory"
    )


@contextlib.contextmanager
def _read_only(folder: Path) -> Iterator[None]:
    """``folder`` as a read-only bind mount of itself (root), else mode 0555 (others)."""
    if os.geteuid() == 0:
        if shutil.which("mount") is None:
            pytest.skip("no mount(8) to make a read-only folder as root")
        done = subprocess.run(
            ["mount", "--bind", "-o", "ro", str(folder), str(folder)], capture_output=True
        )
        if done.returncode != 0:
            pytest.skip(f"cannot bind-mount read-only here: {done.stderr.decode().strip()}")
        try:
            yield
        finally:
            subprocess.run(["umount", str(folder)], check=True)
    else:
        folder.chmod(0o555)
        try:
            yield
        finally:
            folder.chmod(0o755)


def test_serve_with_a_read_only_db_folder(tmp_path):
    folder = tmp_path / "ro"
    folder.mkdir()
    db = folder / "runs.sqlite"
    with _read_only(folder):
        for extra in ((), ("--token", "t")):  # the token file first, or the store itself
            line = _one_error_line(run(*_serve_args(db, tmp_path, *extra)))
            cause = "Read-only file system" if os.geteuid() == 0 else "Permission denied"
            assert line == f"error: --db {db}: cannot write in the folder {folder}: {cause}"


# --- a token file others can read -------------------------------------------------------------


def test_serve_makes_a_readable_token_file_private_with_one_warning(tmp_path):
    db = tmp_path / "runs.sqlite"
    token = tmp_path / "runs.sqlite.token"
    token.write_text("shared-secret\n")
    token.chmod(0o644)
    args = _serve_args(db, tmp_path)
    port = args[args.index("--port") + 1]
    # Output to files: a worker process the server starts may hold a pipe open after it exits.
    out_path, err_path = tmp_path / "out.txt", tmp_path / "err.txt"
    with out_path.open("w") as out, err_path.open("w") as err:
        proc = subprocess.Popen([str(ROWPILOT), *args], stdout=out, stderr=err)
    try:
        deadline = time.monotonic() + 30
        while "operator token:" not in out_path.read_text():
            assert time.monotonic() < deadline and proc.poll() is None, err_path.read_text()
            time.sleep(0.05)
        assert "operator token: shared-secret" in out_path.read_text()
        assert token.stat().st_mode & 0o777 == 0o600
        # The token line comes just before uvicorn binds its port: wait until it answers.
        while True:
            try:
                httpx.get(f"http://127.0.0.1:{port}/api/health", timeout=1)
                break
            except httpx.TransportError:
                assert time.monotonic() < deadline and proc.poll() is None, err_path.read_text()
                time.sleep(0.05)
        # The scheme in lower case is accepted (RFC 7235: case-insensitive).
        r = httpx.post(
            f"http://127.0.0.1:{port}/api/heartbeat",
            headers={"Authorization": "bearer shared-secret"},
            timeout=5,
        )
        assert r.status_code == 200, r.text
    finally:
        proc.terminate()
        proc.wait(timeout=20)
    stderr = err_path.read_text()
    warnings = [ln for ln in stderr.splitlines() if "token file" in ln]
    assert len(warnings) == 1, stderr
    assert "WARNING" in warnings[0] and "mode 0644" in warnings[0] and "now 0600" in warnings[0]
    assert "Traceback" not in stderr


# --- surveys ----------------------------------------------------------------------------------


def test_survey_delete_and_a_broken_survey_in_the_list(tmp_path):
    surveys = tmp_path / "surveys"
    assert run("survey", "new", "keep", "--surveys", str(surveys)).returncode == 0
    # What an older version wrote for --working-width inf.
    (surveys / "old.json").write_text(
        '{"name": "old", "settings": {"working_width_m": Infinity}, "points": {}}\n'
    )
    res = run("survey", "list", "--surveys", str(surveys))
    assert res.returncode == 0, res.stderr
    assert res.stdout.splitlines() == [
        "keep",
        "old  (broken: old.json: invalid survey file: Infinity is not JSON (JSON has no "
        "infinities or NaN))",
    ]
    res = run("survey", "show", "old", "--surveys", str(surveys))
    assert res.returncode == 1 and res.stderr.startswith("error: old.json: invalid survey file")
    res = run("survey", "delete", "old", "--surveys", str(surveys))
    assert (res.returncode, res.stdout, res.stderr) == (0, "deleted survey old\n", "")
    res = run("survey", "delete", "old", "--surveys", str(surveys))
    assert (res.returncode, res.stderr) == (1, "error: no survey 'old'\n")
    assert run("survey", "list", "--surveys", str(surveys)).stdout == "keep\n"


@pytest.mark.parametrize("width", ["inf", "nan", "-inf"])
def test_survey_new_refuses_a_non_finite_width_and_writes_nothing(tmp_path, width):
    surveys = tmp_path / "surveys"
    res = run("survey", "new", "w", f"--working-width={width}", "--surveys", str(surveys))
    assert res.returncode == 1
    assert res.stderr.startswith("error: survey w: settings: working_width_m must be positive")
    assert not (surveys / "w.json").exists()


@pytest.mark.parametrize("name", ["late\n", "a\tb", "x" * 101, "../up"])
def test_survey_new_refuses_a_bad_name(tmp_path, name):
    res = run("survey", "new", name, "--surveys", str(tmp_path))
    assert res.returncode == 1 and res.stderr.startswith("error: invalid survey name"), res.stderr
    assert list(tmp_path.iterdir()) == []


# --- field names ------------------------------------------------------------------------------


def test_field_check_refuses_a_control_character_in_the_fields_own_name(tmp_path):
    from rowpilot.field.io import read_definition, render

    doc = json.loads(str(render(read_definition(EXAMPLE), "geojson")))
    field = next(f for f in doc["features"] if f["properties"]["role"] == "field")
    field["properties"]["name"] = "two\nlines"
    src = tmp_path / "f.geojson"
    src.write_text(json.dumps(doc))
    res = run("field", "check", str(src))
    assert res.returncode == 1
    assert res.stderr == (
        f"error: {src}: name: the field name 'two\\nlines' holds a control character "
        "(U+000A): no NUL, newline, tab or other control character\n"
    )
    field["properties"]["name"] = "  padded  "
    src.write_text(json.dumps(doc))
    dst = tmp_path / "out.geojson"
    assert run("field", "convert", str(src), str(dst)).returncode == 0
    assert json.loads(dst.read_text())["name"] == "padded"
