"""vcmap.run_study and vcmap.validate against the CLI (`vcmap run`, `vcmap validate`)."""
import os
import re
import signal
import subprocess
import threading

import numpy as np
import pytest

import vcmap

h5py = pytest.importorskip("h5py")
pytest.importorskip("xarray")
yaml = pytest.importorskip("yaml")


def datasets(path):
    """{name: (dtype, shape, bytes)} of every dataset of an HDF5 file."""
    out = {}

    def visit(name, obj):
        if isinstance(obj, h5py.Dataset):
            a = np.asarray(obj[()])
            # variable-length strings (object arrays) by value, everything else by its bytes
            out[name] = (str(obj.dtype), obj.shape, repr(a.tolist()) if a.dtype == object else a.tobytes())

    with h5py.File(path, "r") as f:
        f.visititems(visit)
    return out


def assert_same_datasets(a, b):
    da, db = datasets(a), datasets(b)
    assert sorted(da) == sorted(db)
    for name in da:
        assert da[name][:2] == db[name][:2], name
        assert da[name][2] == db[name][2], "dataset %s differs" % name


def cli_run(cli, study, out, *extra):
    subprocess.run([cli, "run", str(study), "-o", str(out), "--threads", "2", "--quiet", *extra], check=True,
                   capture_output=True, text=True)


@pytest.fixture(scope="module")
def small(source_dir):
    return source_dir / "configs" / "studies" / "small_workspace.yaml"


@pytest.fixture(scope="module")
def small_cli(cli, small, tmp_path_factory):
    out = tmp_path_factory.mktemp("cli") / "small_cli.h5"
    cli_run(cli, small, out)
    return out


@pytest.mark.parametrize("threads", [1, 2])
@pytest.mark.parametrize("form", ["path", "str", "dict", "yaml_text"])
def test_run_study_bitwise_equal_to_cli(small, small_cli, tmp_path, threads, form):
    study = {"path": small, "str": str(small), "dict": yaml.safe_load(small.read_text()),
             "yaml_text": small.read_text()}[form]
    out = tmp_path / "py.h5"
    ds = vcmap.run_study(study, out, threads=threads, progress=False)
    assert out.exists() and not os.path.exists(str(out) + ".partial")
    assert_same_datasets(out, small_cli)
    # The returned Dataset is in memory and the file closed: it can be removed at once.
    assert int(ds["status"].size) == 48
    assert re.match(r"^\S+Z python: vcmap.run_study\(", ds.attrs["history"])
    assert ("threads=%d" % threads) in ds.attrs["history"]
    os.remove(out)
    assert float(ds["tip_position"].sum()) == float(ds["tip_position"].sum())  # still readable
    np.testing.assert_array_equal(np.asarray(ds["status"]), 0)


def test_progress_callable_and_text(small, tmp_path, capsys):
    seen = []
    vcmap.run_study(small, tmp_path / "a.h5", threads=1, progress=seen.append)
    assert seen and seen[-1]["done"]
    assert seen[-1]["points_done"] == seen[-1]["points_total"] == 48
    assert seen[-1]["status_counts"]["converged"] == 48
    vcmap.run_study(small, tmp_path / "b.h5", threads=1)
    err = capsys.readouterr().err
    assert "48/48 points (100.0 %)" in err


def test_progress_callable_error_stops_run(small, tmp_path):
    def boom(p):
        raise RuntimeError("stop here")

    with pytest.raises(RuntimeError, match="stop here"):
        vcmap.run_study(small, tmp_path / "c.h5", threads=1, progress=boom)
    assert (tmp_path / "c.h5.partial").exists()
    vcmap.run_study(small, tmp_path / "c.h5", threads=1, resume=True, progress=False)
    assert (tmp_path / "c.h5").exists()


def parse_cli_validate(text):
    r = {}
    m = re.search(r"^grid: (\d+) row\(s\) x (\d+) points$", text, re.M)
    r["rows"], r["row_length"] = int(m.group(1)), int(m.group(2))
    r["points"] = int(re.search(r"^(\d+) points$", text, re.M).group(1))
    r["expected_bytes"] = int(re.search(r"^expected output: (\d+) bytes", text, re.M).group(1))
    r["variables"] = re.search(r"^outputs: (.*)$", text, re.M).group(1).split()
    r["axes"] = {m.group(1): int(m.group(2)) for m in re.finditer(r"^  (\w+): (\d+) value\(s\)", text, re.M)}
    return r


@pytest.mark.parametrize("name", ["small_workspace.yaml", "discrepancy.yaml", "workspace.yaml"])
def test_validate_equals_cli(cli, source_dir, name):
    path = source_dir / "configs" / "studies" / name
    if not path.exists():
        pytest.skip("no %s" % path)
    text = subprocess.run([cli, "validate", str(path)], check=True, capture_output=True, text=True).stdout
    want = parse_cli_validate(text)
    got = vcmap.validate(path)
    for key, value in want.items():
        assert got[key] == value, key
    assert list(got["axes"]) == list(want["axes"])
    assert got["points"] == got["rows"] * got["row_length"]
    assert vcmap.validate(yaml.safe_load(path.read_text()))["expected_bytes"] == want["expected_bytes"]


def test_validate_errors():
    with pytest.raises(ValueError, match=r"<dict>:\d+"):
        vcmap.validate({"axes": [{"param": "no_such_param", "values": [1, 2]}]})
    with pytest.raises(ValueError, match="nope.yaml"):
        vcmap.validate("configs/studies/nope.yaml")
    with pytest.raises(TypeError):
        vcmap.validate(42)


def test_output_errors(small, tmp_path):
    out = tmp_path / "e.h5"
    vcmap.run_study(small, out, threads=1, progress=False)
    with pytest.raises(ValueError, match="force=True") as e:
        vcmap.run_study(small, out, threads=1, progress=False)
    assert "e.h5" in str(e.value)
    vcmap.run_study(small, out, threads=1, progress=False, force=True)  # overwrites
    with pytest.raises(ValueError, match="exclude each other"):
        vcmap.run_study(small, out, resume=True, force=True)
    with pytest.raises(ValueError, match="partial"):
        vcmap.run_study(small, tmp_path / "none.h5", resume=True, progress=False)
    with pytest.raises(ValueError, match="backend"):
        vcmap.run_study(small, tmp_path / "x.h5", backend="cuda")


def test_keyboard_interrupt_leaves_resumable_partial(cli, source_dir, tmp_path):
    # A study long enough to be interrupted 0.3 s in: 80,000 points, about 1.2 s on one
    # thread (the shipped discrepancy study, 14,880 points, now takes 0.4 s and a run
    # could finish first).
    study = source_dir / "tests" / "data" / "studies" / "cli_long_mpi.yaml"
    out = tmp_path / "k.h5"
    timer = threading.Timer(0.3, os.kill, (os.getpid(), signal.SIGINT))
    timer.start()
    try:
        with pytest.raises(KeyboardInterrupt):
            vcmap.run_study(study, out, threads=1, progress=False)
    finally:
        timer.cancel()
    partial = tmp_path / "k.h5.partial"
    assert partial.exists() and not out.exists()
    with h5py.File(partial, "r") as f:
        done = np.asarray(f["done"][()])
    assert 0 < done.sum() < done.size  # some rows written, not all
    # A changed study is refused, naming the mismatch.
    changed = yaml.safe_load(study.read_text())
    changed["conditions"] = {"feed": "30mm"}
    with pytest.raises(ValueError, match="study changed"):
        vcmap.run_study(changed, out, threads=1, resume=True, progress=False)
    # Without resume=True the .partial is in the way.
    with pytest.raises(ValueError, match="resume=True"):
        vcmap.run_study(study, out, threads=1, progress=False)
    ds = vcmap.run_study(study, out, threads=2, resume=True, progress=False)
    assert not partial.exists() and out.exists()
    assert int(ds["done"].sum()) == ds["done"].size
    # Equal to an uninterrupted run of the CLI.
    ref = tmp_path / "ref.h5"
    cli_run(cli, study, ref)
    assert_same_datasets(out, ref)
