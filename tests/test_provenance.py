"""What software made a run (upright_cli.provenance): the source digest follows every byte of
the package's code and data, every log records the software, and a Ray worker with other
software than its driver refuses the run."""

import importlib.metadata
import json
import platform
import shutil

import pytest

from upright_cli import __version__
from upright_cli.errors import UprightError
from upright_cli.provenance import _PACKAGE, NUMERIC_PACKAGES, differences, machine, software, source_digest


def test_the_source_digest_changes_with_any_file_and_only_with_its_contents(tmp_path):
    copy = tmp_path / "pkg"
    shutil.copytree(_PACKAGE, copy, ignore=shutil.ignore_patterns("__pycache__"))  # data/ links become files
    assert (copy / "data" / "robots" / "thing.yaml").is_file()
    assert source_digest(copy) == source_digest(_PACKAGE)  # a copy elsewhere: the same digest
    robot = copy / "data" / "robots" / "thing.yaml"
    robot.write_bytes(robot.read_bytes() + b" ")  # one byte of shipped data
    changed = source_digest(copy)
    assert changed != source_digest(_PACKAGE)
    (copy / "mpc" / "notes.py").write_text("")  # a new (empty) module counts too
    assert source_digest(copy) not in (changed, source_digest(_PACKAGE))
    (copy / "mpc" / "notes.py").unlink()
    assert source_digest(copy) == changed
    (copy / "mpc" / "__pycache__").mkdir()
    (copy / "mpc" / "__pycache__" / "x.py").write_text("stale")  # caches do not
    assert source_digest(copy) == changed


def test_software_names_python_upright_and_the_numeric_packages():
    s = software()
    assert s["python"] == platform.python_version() and s["upright"] == __version__
    assert s["upright_source"] == source_digest() and len(s["upright_source"]) == 16
    for name in NUMERIC_PACKAGES:
        assert s[name] == importlib.metadata.version(name)


def test_differences_name_each_entry_that_differs():
    a = {"python": "3.11.7", "pybullet": "3.2.7", "daqp": "0.11.0"}
    b = {"python": "3.11.7", "pybullet": "3.2.5", "piqp": "0.7.0"}
    assert differences(a, b) == ["daqp 0.11.0 here, none there", "piqp none here, 0.7.0 there",
                                 "pybullet 3.2.7 here, 3.2.5 there"]
    assert differences(a, dict(a)) == []


def test_every_log_records_the_software_that_wrote_it(tmp_path):
    from mcap.reader import make_reader

    from upright_cli.log import RunLogWriter

    with RunLogWriter(tmp_path / "run.mcap") as w:
        w.write("/run/summary", 0.0, {"sim_s": 0.0})
    with open(tmp_path / "run.mcap", "rb") as f:
        meta = {m.name: m.metadata for m in make_reader(f).iter_metadata()}
    assert json.loads(meta["upright"]["software"]) == software()
    assert json.loads(meta["upright"]["machine"]) == machine()


def test_the_machine_names_the_cpu_and_the_blas_kernel_numpy_runs_on():
    """The BLAS entry is threadpoolctl's view of the libraries loaded, so numpy's own is in it,
    with the kernel it dispatched to (what makes two CPUs' last bits differ)."""
    from threadpoolctl import threadpool_info

    m = machine()
    assert set(m) == {"cpu", "blas"} and m["cpu"] and m["cpu"] != "unknown"
    numpy_blas = [i for i in threadpool_info() if i.get("user_api") == "blas" and "numpy" in i["filepath"]]
    assert numpy_blas and m["blas"] != "unknown"  # a wheel of numpy carries its OpenBLAS
    for i in numpy_blas:
        assert f"{i['internal_api']} {i['version']}" in m["blas"]
        if i.get("architecture"):
            assert f"{i['internal_api']} {i['version']} {i['architecture']}" in m["blas"]


def test_a_worker_with_other_software_than_its_driver_refuses_the_run(tmp_path):
    from upright_cli.ray_engine import simulate_remote
    from upright_cli.sim import SimOptions

    driver = {**software(), "pybullet": "3.2.5", "upright_source": "0" * 16}
    options = SimOptions(duration=0.05, out=str(tmp_path))
    with pytest.raises(UprightError) as e:
        simulate_remote(options, driver)
    message = str(e.value)
    assert "\n" not in message and "install the same upright and packages on every node" in message
    assert f"pybullet {software()['pybullet']} here, 3.2.5 there" in message and "upright_source" in message
    assert not list(tmp_path.iterdir())  # nothing simulated, nothing written
    data, summary = simulate_remote(options, software())  # the same software: the run is made
    assert summary["sim_s"] == pytest.approx(0.05) and data[:8] == b"\x89MCAP0\r\n"
