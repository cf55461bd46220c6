"""The batch on a Dask cluster (``--dask ADDRESS``): placeholder until written."""

from __future__ import annotations


def run_dask(jobs: list[dict], address: str, quiet: bool, out: list[dict]) -> list[dict]:
    raise NotImplementedError
