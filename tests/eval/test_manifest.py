"""The manifest's machine entry: the CPU as Linux describes it and the workers' thread counts
(what spawned workers see is checked in ``test_worker_deaths``)."""

from __future__ import annotations

from eval.config import RunConfig
from eval.results.manifest import _processor, manifest

# Two logical CPUs on each of two cores (hyper-threading), as /proc/cpuinfo lists them.
_CPUINFO = "".join(
    f"processor\t: {n}\nmodel name\t: Example CPU 9000\nphysical id\t: 0\ncore id\t\t: {n % 2}\n\n"
    for n in range(4)
)


def test_physical_cores_count_each_core_once_however_many_threads_it_runs(tmp_path):
    cpuinfo = tmp_path / "cpuinfo"
    cpuinfo.write_text(_CPUINFO)
    assert _processor(str(cpuinfo)) == {"cpu": "Example CPU 9000", "physical_cores": 2}


def test_a_cpuinfo_without_cores_or_at_all_says_only_what_it_knows(tmp_path):
    cpuinfo = tmp_path / "cpuinfo"
    cpuinfo.write_text("processor\t: 0\nmodel name\t: Example CPU 9000\n\n")
    assert _processor(str(cpuinfo)) == {"cpu": "Example CPU 9000"}
    assert _processor(str(tmp_path / "absent")) == {}


def test_the_manifest_names_the_workers_thread_counts(monkeypatch):
    monkeypatch.setenv("OPENBLAS_NUM_THREADS", "4")
    monkeypatch.delenv("OMP_NUM_THREADS", raising=False)
    monkeypatch.delenv("MKL_NUM_THREADS", raising=False)
    expected = {"OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "4", "MKL_NUM_THREADS": "1"}
    assert manifest(RunConfig(), {})["machine"]["worker_threads"] == expected
