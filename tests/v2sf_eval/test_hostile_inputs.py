"""Bad files given to the command lines: one line naming the file and the problem, exit 1, no traceback unless
--debug; nothing run, written or left behind."""

import json
import os
import subprocess
import sys

import numpy as np
import pytest

from v2sf_data import cli as data_cli
from v2sf_eval import cli as eval_cli
from v2sf_eval.runner import STAGING_PREFIX, EvaluationRequest, evaluate, remove_dead_staging


def one_line_error(capsys, code, *, expected_code=1):
    captured = capsys.readouterr()
    assert code == expected_code
    lines = [line for line in captured.err.splitlines() if line.strip()]
    assert len(lines) == 1 and "Traceback" not in captured.err, captured.err
    return lines[0]


def test_deep_json_and_a_replaced_rollout_end_in_one_line(tmp_path, capsys):
    deep = tmp_path / "deep.json"
    deep.write_text("[" * 200_000)
    line = one_line_error(capsys, eval_cli.main(["show", str(deep)]))
    assert str(deep) in line and "nested too deeply" in line
    with pytest.raises(ValueError, match="nested too deeply"):  # --debug lets the exception through
        eval_cli.main(["--debug", "show", str(deep)])
    result = tmp_path / "r.json"
    result.write_text("{}")
    rollouts = tmp_path / "rollouts" / "r"
    rollouts.mkdir(parents=True)
    np.savez(rollouts / "x.npz", other=np.zeros(3))
    line = one_line_error(capsys, eval_cli.main(["view", str(result), "--out", str(tmp_path / "x.rrd")]))
    assert str(rollouts / "x.npz") in line and "not a roll-out" in line and not (tmp_path / "x.rrd").exists()


def test_an_absurd_image_scale_is_refused_with_one_line(tiny_recordings, tmp_path, capsys):
    top = tiny_recordings[0] / "top.mp4"
    code = data_cli.main(["extract-video", str(top), "--px-per-m", "1e300", "--species", "bluegill",
                          "--out", str(tmp_path / "out")])
    line = one_line_error(capsys, code)
    assert "--px-per-m 1e+300" in line and str(top) in line and not (tmp_path / "out").exists()


def test_results_pointing_at_a_file_is_refused_before_any_work(tmp_path):
    target = tmp_path / "results.json"
    target.write_text("mine")
    with pytest.raises(ValueError, match="results.json: is a file, not a results folder"):
        evaluate(tmp_path / "missing.safetensors", EvaluationRequest(), results_dir=target)
    assert target.read_text() == "mine"


def test_staging_left_by_a_killed_submit_is_removed_by_the_next(tmp_path):
    dead = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"], capture_output=True, text=True)
    pid = int(dead.stdout)
    import socket

    host = socket.gethostname()
    left = tmp_path / f"{STAGING_PREFIX}{host}-{pid}-abc"
    alive = tmp_path / f"{STAGING_PREFIX}{host}-{os.getpid()}-def"
    elsewhere = tmp_path / f"{STAGING_PREFIX}another-host-{pid}-ghi"
    for folder in (left, alive, elsewhere):
        (folder / "rollouts").mkdir(parents=True)
    assert remove_dead_staging(tmp_path) == [left]
    assert not left.exists() and alive.exists() and elsewhere.exists()
    with pytest.raises(ValueError):  # a failing submit also leaves nothing, and sweeps the dead run's folder
        evaluate(tmp_path / "missing.safetensors", EvaluationRequest(), results_dir=tmp_path)
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted([alive.name, elsewhere.name])


def test_validate_names_bad_sidecars_and_headers_in_one_line(tmp_path, capsys):
    import torch

    path = tmp_path / "p.pt"
    torch.jit.script(torch.nn.Linear(3, 2)).save(str(path))
    (tmp_path / "p.pt.json").write_text(json.dumps(["free_swimming"]))
    line = one_line_error(capsys, eval_cli.main(["validate", str(path)]))
    assert "p.pt.json: must be a JSON object" in line
