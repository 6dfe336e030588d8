"""Test options: ``--runslow`` runs the tests marked ``slow`` (the long reproductions of the
paper, as HOOMD's ``--validate``); without it they are skipped, with the reason.

``--no-skipped-modules`` (on by default where the environment says ``CI=true``, as ``.ci/run``
does, so that CI runs exactly the README's test command) fails the session when a test module is
skipped whole: collected as skipped (a module-level ``importorskip`` of a missing package) or
every one of its tests skipped for a reason other than ``--runslow``.  A module skipped for a
missing package is a test that never runs on a new machine."""

import os

import pytest

SLOW_REASON = "a long reproduction: run with --runslow"


def pytest_addoption(parser):
    parser.addoption("--runslow", action="store_true", default=False,
                     help="also run the tests marked slow (long reproductions of the paper)")
    parser.addoption("--no-skipped-modules", action="store_true",
                     default=os.environ.get("CI", "").lower() == "true",
                     help="fail if a test module is skipped whole (e.g. for a missing package); "
                          "on by default with CI=true")


def pytest_collection_modifyitems(config, items):
    if config.getoption("--runslow"):
        return
    skip = pytest.mark.skip(reason=SLOW_REASON)
    for item in items:
        if "slow" in item.keywords:
            item.add_marker(skip)


#: module -> {"ran": whether a test of it ran, "skipped": the reasons of its skips}
_MODULES: dict[str, dict] = {}


def _module(nodeid: str) -> dict:
    return _MODULES.setdefault(nodeid.split("::")[0], {"ran": False, "skipped": []})


def _reason(report) -> str:
    longrepr = report.longrepr
    return str(longrepr[2] if isinstance(longrepr, tuple) else longrepr)


def pytest_collectreport(report):
    if report.skipped and report.nodeid.endswith(".py"):  # a module skipped at import
        _module(report.nodeid)["skipped"].append(_reason(report))


def pytest_runtest_logreport(report):
    m = _module(report.nodeid)
    if report.skipped and not hasattr(report, "wasxfail"):
        reason = _reason(report)
        if SLOW_REASON not in reason:
            m["skipped"].append(reason)
    elif report.when == "call":
        m["ran"] = True


def pytest_sessionfinish(session, exitstatus):
    if not session.config.getoption("--no-skipped-modules"):
        return
    whole = {name: m["skipped"] for name, m in _MODULES.items()
             if m["skipped"] and not m["ran"]}
    if not whole:
        return
    tr = session.config.pluginmanager.get_plugin("terminalreporter")
    for name, reasons in sorted(whole.items()):
        line = f"--no-skipped-modules: skipped whole: {name} ({reasons[0]})"
        if tr is not None:
            tr.write_line(line, red=True)
        else:  # pragma: no cover
            print(line)
    session.exitstatus = pytest.ExitCode.TESTS_FAILED
