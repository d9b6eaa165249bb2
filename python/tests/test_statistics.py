"""Statistics files from Python (docs/python.md, "Statistics files"): read what cml stats
writes, merge, write both versions back, and fit from the merge as from the logs together."""

import subprocess
import zlib

import numpy as np
import pytest

import cml
from conftest import ACTION, STATE, write_log


def test_merged_statistics_fit_as_the_logs_together(tmp_path, cml_binary):
    logs = [tmp_path / f"{name}.csv" for name in "ab"]
    for i, log in enumerate(logs):
        write_log(log, episodes=2, steps=150, seed=20 + i)
    parts = [cml.statistics_of_log(log, STATE, ACTION) for log in logs]
    merged = cml.merge_statistics(parts)
    assert merged.count == parts[0].count + parts[1].count
    assert merged.data == f"{logs[0]} + {logs[1]}"
    model, _ = cml.fit_statistics(merged)

    # The command line's per-log merge: the same model, bit for bit.
    out = tmp_path / "logs.json"
    subprocess.run([cml_binary, "fit", "--data", *map(str, logs), "--state", ",".join(STATE),
                    "--action", ",".join(ACTION), "--out", str(out), "-q"], check=True)
    cli = cml.load(out)
    for mine, theirs in zip(model.outputs, cli.model_.outputs):
        assert np.array_equal(mine.coefficients, theirs.coefficients)

    # What cml stats wrote reads the same, and Python writes both versions back bit for bit.
    written = tmp_path / "a.stats"
    subprocess.run([cml_binary, "stats", "--data", str(logs[0]), "--state", ",".join(STATE),
                    "--action", ",".join(ACTION), "--out", str(written), "-q"], check=True)
    read = cml.read_statistics(written)
    assert np.array_equal(read.sxx, parts[0].sxx)
    for binary in (True, False):
        path = tmp_path / f"back-{binary}.stats"
        cml.write_statistics(read, path, binary=binary)
        back = cml.read_statistics(path)
        assert np.array_equal(back.sxx, read.sxx) and np.array_equal(back.sxy, read.sxy)
        assert np.array_equal(back.mean_features, read.mean_features)
    # Version 2 is a JSON header line and the doubles, readable without cml.
    header, payload = written.read_bytes().split(b"\n", 1)
    import json
    head = json.loads(header)
    assert head["version"] == 2 and zlib.crc32(payload) == head["payload"]["crc32"]
    k = len(head["basis"]["features"])
    means = np.frombuffer(payload, dtype="<f8", count=k)
    assert np.array_equal(means, read.mean_features)


def test_statistics_of_other_things_do_not_merge(tmp_path):
    log = tmp_path / "a.csv"
    write_log(log, episodes=1, steps=100, seed=3)
    quadratic = cml.statistics_of_log(log, STATE, ACTION)
    options = cml.FitOptions()
    options.degree = 1
    linear = cml.statistics_of_log(log, STATE, ACTION, options=options)
    with pytest.raises(ValueError, match="b.stats: basis.spec: expected 'poly:2' "
                                         r"\(as in a.stats\), got 'poly:1'"):
        cml.merge_statistics([quadratic, linear], ["a.stats", "b.stats"])
    damaged = tmp_path / "d.stats"
    cml.write_statistics(quadratic, damaged)
    data = bytearray(damaged.read_bytes())
    data[-1] ^= 1
    damaged.write_bytes(bytes(data))
    with pytest.raises(ValueError, match="d.stats: payload: the CRC-32"):
        cml.read_statistics(damaged)
