"""Test options: ``--runslow`` runs the tests marked ``slow`` (the long reproductions of the
paper, as HOOMD's ``--validate``); without it they are skipped, with the reason."""

import pytest


def pytest_addoption(parser):
    parser.addoption("--runslow", action="store_true", default=False,
                     help="also run the tests marked slow (long reproductions of the paper)")


def pytest_collection_modifyitems(config, items):
    if config.getoption("--runslow"):
        return
    skip = pytest.mark.skip(reason="a long reproduction: run with --runslow")
    for item in items:
        if "slow" in item.keywords:
            item.add_marker(skip)
