"""``piezonav reproduce`` / ``piezonav report`` refuse what is not theirs with one line and exit 2."""

from __future__ import annotations

from piezonav.cli import main


def test_reproduce_refuses_a_foreign_directory(tmp_path, capsys):
    (tmp_path / "thesis.tex").write_text("mine")
    assert main(["reproduce", "--quick", "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert "not a piezonav results directory" in err and err.count("\n") == 1
    assert (tmp_path / "thesis.tex").read_text() == "mine" and sorted(p.name for p in tmp_path.iterdir()) == ["thesis.tex"]


def test_report_refuses_empty_and_half_written_directories(tmp_path, capsys):
    assert main(["report", str(tmp_path)]) == 2
    assert "no manifest.json" in capsys.readouterr().err
    (tmp_path / "manifest.json").write_text('{"format": "piezonav-reproduce/2", "cel')
    assert main(["report", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert "unreadable manifest" in err and err.count("\n") == 1


def test_reproduce_rejects_bad_workers(tmp_path, capsys):
    assert main(["reproduce", "--quick", "--workers", "0", "--out", str(tmp_path / "r")]) == 2
    assert "--workers" in capsys.readouterr().err
