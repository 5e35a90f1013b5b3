"""The launcher finishes its children by their reports, not their exits (fleet/children.py).

Each child here is a real subprocess (a few lines of Python) with its output in a log file, as `fleet up`
starts them; the stop timeouts are shortened so the tests take about a second each.
"""

from __future__ import annotations

import sys
import time

import pytest

from fleet import children as children_module
from fleet.child_logs import ChildLogs
from fleet.children import Child, child_environment, child_status, closing_report, finish

REPORT = 'import json, signal, sys, time\n'
# a process that, on SIGINT, prints its report and then hangs: a straggler on a loaded machine
STRAGGLER = REPORT + (
    "def stop(*_):\n"
    "    print(json.dumps({'done': True}), flush=True)\n"
    "    signal.signal(signal.SIGINT, signal.SIG_IGN)\n"
    "    time.sleep(60)\n"
    "signal.signal(signal.SIGINT, stop)\n"
    "print('ready', flush=True)\n"
    "time.sleep(60)\n")
# a process that ignores SIGINT and never reports
DEAF = REPORT + "signal.signal(signal.SIGINT, signal.SIG_IGN)\nprint('ready', flush=True)\ntime.sleep(60)\n"
# a process that reports and exits on SIGINT, as every fleet process does
POLITE = REPORT + (
    "def stop(*_):\n"
    "    print(json.dumps({'done': True}), flush=True)\n"
    "    sys.exit(0)\n"
    "signal.signal(signal.SIGINT, stop)\n"
    "print('ready', flush=True)\n"
    "time.sleep(60)\n")
FAILING = "import sys\nprint('ready', flush=True)\nsys.stderr.write('no such vehicle\\n')\nsys.exit(2)\n"


@pytest.fixture
def short_timeouts(monkeypatch):
    monkeypatch.setattr(children_module, "STOP_TIMEOUT_S", 3.0)
    monkeypatch.setattr(children_module, "EXIT_GRACE_S", 0.5)


def _start(tmp_path, **scripts: str) -> tuple[list[Child], ChildLogs]:
    logs = ChildLogs(tmp_path)
    kids = [Child(name, [sys.executable, "-c", code]) for name, code in scripts.items()]
    for c in kids:
        c.process = logs.start(c.name, c.argv, {})
    deadline = time.monotonic() + 30.0
    while not all("ready" in logs.output_since_start(c.name) for c in kids):
        assert time.monotonic() < deadline, "the children did not start within 30 s"
        time.sleep(0.02)  # polling files the children write, bounded by the deadline
    return kids, logs


def test_a_straggler_that_reported_is_killed_without_a_problem(tmp_path, short_timeouts):
    """A child that printed its report but does not exit is killed after the grace, and that is no failure;
    the others are finished as they reported."""
    kids, logs = _start(tmp_path, polite=POLITE, straggler=STRAGGLER)
    started = time.monotonic()
    finish(kids, logs)
    took = time.monotonic() - started
    logs.collect(kids)
    polite, straggler = kids
    assert child_status(polite) == ("reported, exited with code 0", None, None)
    assert child_status(straggler) == ("reported, then killed by the launcher (it did not exit in time)", None, None)
    assert took < children_module.STOP_TIMEOUT_S  # it did not wait out the full stop timeout


def test_a_child_that_neither_exits_nor_reports_is_killed_at_the_timeout_and_noted(tmp_path, short_timeouts):
    kids, logs = _start(tmp_path, deaf=DEAF)
    started = time.monotonic()
    finish(kids, logs)
    assert time.monotonic() - started >= children_module.STOP_TIMEOUT_S
    logs.collect(kids)
    described, problem, note = child_status(kids[0])
    assert described == "killed by the launcher without a report" and problem is None
    assert "deaf neither exited nor reported" in note


def test_a_child_that_failed_on_its_own_is_a_problem_with_its_error(tmp_path, short_timeouts):
    kids, logs = _start(tmp_path, failing=FAILING)
    kids[0].process.wait(timeout=30)
    finish(kids, logs)
    logs.collect(kids)
    described, problem, _ = child_status(kids[0])
    assert described == "exited with code 2" and problem == "failing exited with code 2: no such vehicle"


def test_a_restarted_childs_report_is_its_own(tmp_path):
    """Output of a restarted child follows its predecessor's in one file: only the newest process's report
    counts, so a report the predecessor printed does not stand for the replacement."""
    logs = ChildLogs(tmp_path)
    first = logs.start("usv", [sys.executable, "-c", "print('{\"n\": 1}')"], {})
    first.wait(timeout=30)
    second = logs.start("usv", [sys.executable, "-c", "print('no report')"], {})
    second.wait(timeout=30)
    assert closing_report(logs.output_since_start("usv")) is None
    assert (tmp_path / "logs" / "usv.stdout").read_text().startswith('{"n": 1}')


@pytest.mark.parametrize(("output", "report"), [
    ('starting\n{"a": 1}\n', {"a": 1}),
    ('{"a": 1}\n{"a": 2}\n', {"a": 2}),
    ('{"a": 1', None),  # cut off mid-line: no report yet
    ("no json here\n", None),
    ("[1, 2]\n", None),
])
def test_closing_report_is_the_last_whole_json_object_line(output, report):
    assert closing_report(output) == report


def test_a_killed_child_is_due_again_after_the_backoff_up_to_the_limit_and_counted():
    """Limit 2, backoff 1 s: killed at 10 s, due from 11 s, once; killed again, due again; a third kill is
    not; a kill said twice while due schedules one restart."""
    from fleet.children import RestartSchedule

    schedule = RestartSchedule(2, 1.0)
    schedule.killed("usv2", 10.0)
    schedule.killed("usv2", 10.5)  # the same death seen again: still one restart
    assert schedule.pending and not schedule.due("usv2", 10.9)
    assert schedule.due("usv2", 11.0) and not schedule.due("usv2", 11.1) and not schedule.pending
    schedule.killed("usv2", 20.0)
    assert schedule.due("usv2", 21.5)
    schedule.killed("usv2", 30.0)
    assert not schedule.pending and not schedule.due("usv2", 40.0)
    assert dict(schedule.counts) == {"usv2": 2}
    never = RestartSchedule(0, 1.0)
    never.killed("gcs", 5.0)
    assert not never.pending and dict(never.counts) == {"gcs": 0}  # killed, counted as never restarted


def test_children_get_one_blas_thread_unless_the_operator_chose_and_the_signing_variables_last(monkeypatch):
    monkeypatch.delenv("OPENBLAS_NUM_THREADS", raising=False)
    monkeypatch.setenv("FLEET_SIGNING_KEY_FILE", "/elsewhere")
    env = child_environment({"FLEET_SIGNING_KEY_FILE": "/run/signing.key"})
    assert env["OPENBLAS_NUM_THREADS"] == "1" and env["PYTHONUNBUFFERED"] == "1"
    assert env["FLEET_SIGNING_KEY_FILE"] == "/run/signing.key"
    monkeypatch.setenv("OPENBLAS_NUM_THREADS", "4")
    assert child_environment({})["OPENBLAS_NUM_THREADS"] == "4"
