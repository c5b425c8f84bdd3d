"""Fixtures shared by the test files."""

import logging

import pytest


@pytest.fixture(scope="module")
def cluster():
    """One worker thread in this process (its runs see this process's patches), over TCP so that
    the command line reaches it with --scheduler: (its address, a Client of it)."""
    from dask.distributed import Client, LocalCluster
    c = LocalCluster(n_workers=1, threads_per_worker=1, processes=False, protocol="tcp",
                     dashboard_address=None, silence_logs=logging.ERROR)
    client = Client(c)
    yield c.scheduler_address, client
    client.close()
    c.close()
