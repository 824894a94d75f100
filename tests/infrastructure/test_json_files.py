"""JSON files are read and written whole, and every failure is the caller's error type naming the file."""

import json

import pytest

from infrastructure.json_files import read_json, write_json


class Complaint(Exception):
    pass


def test_a_written_document_reads_back_and_leaves_no_temporary_file(tmp_path):
    path = write_json(tmp_path / "deeper" / "doc.json", {"b": [1, 2], "a": None}, "document", Complaint, indent=1, sort_keys=True)
    assert path.read_text() == json.dumps({"a": None, "b": [1, 2]}, indent=1, sort_keys=True) + "\n"
    assert read_json(path, "document", Complaint) == {"a": None, "b": [1, 2]}
    assert [p.name for p in path.parent.iterdir()] == ["doc.json"]


@pytest.mark.parametrize("content, complaint", [(None, "cannot read baseline"), ("{not json", "is not JSON"),
                                                (b"\xff\xfe", "is not JSON")])
def test_unreadable_files_raise_the_callers_error_naming_the_file(tmp_path, content, complaint):
    path = tmp_path / "baseline.json"
    if isinstance(content, str):
        path.write_text(content)
    elif content is not None:
        path.write_bytes(content)
    with pytest.raises(Complaint, match=complaint) as raised:
        read_json(path, "baseline", Complaint)
    assert str(path) in str(raised.value) and "\n" not in str(raised.value)


def test_an_unwritable_path_raises_the_callers_error_and_keeps_the_old_file(tmp_path):
    (tmp_path / "taken").mkdir()
    with pytest.raises(Complaint, match="cannot write report .*taken"):
        write_json(tmp_path / "taken", {"x": 1}, "report", Complaint)
    assert [p.name for p in tmp_path.iterdir()] == ["taken"]
