"""The paired comparison of two unfolding runs reads only the specs both have."""

from __future__ import annotations

import json

import pytest

from evaluation.diagnostics.unfold_paired import failure_cause, main, paired, read_trials, spec_key


def _row(cat, idx, variant, method, pick, unfolded, actions=1, error="", edge=True, on_flap=True, place=0.01, seconds=10.0):
    rule = "watershed+bumpiness" if method == "thesis" else "threshold+crease"
    return {"spec": {"category": cat, "index": idx, "variant": variant, "method": method, "seed": 0, "folds": 1},
            "success": {"segmentation": True, "clustering": True, "pick_place": pick}, "unfolded": unfolded,
            "actions": actions, "stop": "plan: unfolded", "error": error, "fold_edge_on_line": {rule: edge},
            "pick_on_flap": on_flap, "place_error_m": place, "seconds": {"total": seconds}}  # fmt: skip


def _write(folder, rows, cut=False):
    folder.mkdir()
    text = "".join(json.dumps(r) + "\n" for r in rows) + ('{"spec": {"categ' if cut else "")
    (folder / "trials.jsonl").write_text(text)
    return folder


def test_only_shared_specs_count_and_each_run_keeps_its_outcome(tmp_path, capsys):
    slow = _row("pants", 1, "3d", "thesis", True, False, 4, seconds=30.0)
    a = _write(tmp_path / "fine", [_row("skirt", 0, "3d", "thesis", True, True), slow,
                                   _row("polo", 0, "3d", "thesis", True, True)], cut=True)  # fmt: skip
    b = _write(tmp_path / "coarse", [_row("skirt", 0, "3d", "thesis", False, False, place=0.06),
                                     _row("pants", 1, "3d", "thesis", False, True, 2, "boom", place=0.2)])
    n, counts = paired({"fine": read_trials(a), "coarse": read_trials(b)})
    assert n == 2  # polo is only in one run; the killed last line is skipped
    fine, coarse = counts[("3d", "thesis", "fine")], counts[("3d", "thesis", "coarse")]
    assert (fine["trials"], fine["pick_place"], fine["unfolded"], fine["errors"]) == (2, 2, 1, 0)  # 4 actions is not within 3
    assert (coarse["trials"], coarse["pick_place"], coarse["unfolded"], coarse["errors"]) == (2, 0, 1, 1)
    assert coarse["place off"] == 2 and fine["place off"] == 0
    # the thesis's own rule on the line in every row here; polo's success is not shared
    assert (fine["edge on the line"], fine["pick & place, edge on"], fine["pick & place, edge off"]) == (2, 2, 0)
    off = _row("skirt", 0, "3d", "ours", True, False, edge=False)
    off["fold_edge_on_line"]["watershed+bumpiness"] = True  # another rule's verdict is not read
    c = paired({"x": {spec_key(off): off}})[1][("3d", "ours", "x")]
    assert (c["edge on the line"], c["pick & place, edge on"], c["pick & place, edge off"]) == (0, 0, 1)
    out = main([str(a), str(b)]) == 0 and capsys.readouterr().out
    assert "| 3d | thesis | fine | 2 | 2 | 2 | 2 | 1 | 0 | 20 | 0.01 |" in out and "| 3d | thesis | coarse | 2 | 0 | 0 | 0 | 2 |" in out
    assert "| 3d | thesis | fine | 2 | 2 | 2 | 0 |" in out  # the third table: edge on the line, successes with it
    out = main([str(a), str(b), "--indices", "1-3"]) == 0 and capsys.readouterr().out
    assert out.startswith("1 shared trials") and "| 3d | thesis | fine | 1 | 1 | 1 | 1 | 0 | 0 | 30 |" in out


def test_bad_folders_say_what_was_expected(tmp_path, capsys):
    assert main([str(tmp_path)]) == 2 and "two or more" in capsys.readouterr().err
    assert main([str(tmp_path), str(tmp_path)]) == 2 and "expected the trials.jsonl" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main([str(tmp_path), str(tmp_path), "--indices", "4-1"])
    assert "expected 0 <= A <= B" in capsys.readouterr().err
    _write(tmp_path / "iron", [{"trial": 1}])
    assert main([str(tmp_path / "iron"), str(tmp_path / "iron")]) == 2 and "expected unfolding rows" in capsys.readouterr().err


def test_a_failed_pick_and_place_is_put_down_to_the_first_part_that_failed():
    assert failure_cause(_row("skirt", 0, "3d", "thesis", False, False, place=None)) == "no action"
    assert failure_cause(_row("skirt", 0, "3d", "thesis", False, False, edge=False, on_flap=False, place=0.5)) == "fold edge off the line"
    assert failure_cause(_row("skirt", 0, "3d", "ours", False, False, on_flap=False, place=0.5)) == "pick off the flap"
    assert failure_cause(_row("skirt", 0, "3d", "ours", False, False, place=0.06)) == "place off"
    # the method's own rule is read: ours judged by the crease rule, not by bumpiness
    row = _row("skirt", 0, "3d", "ours", False, False, place=0.06)
    row["fold_edge_on_line"] = {"watershed+bumpiness": False, "threshold+crease": True}
    assert failure_cause(row) == "place off"
    with pytest.raises(ValueError, match="every part of it passed"):
        failure_cause(_row("skirt", 0, "3d", "thesis", False, False))
    row["fold_edge_on_line"] = {"watershed+bumpiness": True}
    with pytest.raises(ValueError, match="expected the fold edge of rule 'threshold\\+crease'"):
        failure_cause(row)
