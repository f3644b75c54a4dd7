"""The files the package makes beside and inside ``--out`` (scara.outdir, scara.lockfile,
scara.manifest): never written through a symbolic link, a folder replaced only when it holds
nothing but what the package wrote there, and one-line errors for a locked folder, a long
folder name and a deleted current folder.

Each "user's file" below is checked byte for byte (its SHA-256) after the refusal.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
from pathlib import Path

import pytest
from scara.errors import OutputError

from scara import io, manifest, outdir
from scara.cli import DEFAULT_OUT, _output, main
from tests.test_campaign import _files

FILES = {  # a small result: two files at the top, two in a sub-folder
    "summary.json": b'{"rms": 0.001}\n',
    "report.md": b"# A study\n",
    "control/adaptive.npz": b"\x93NUMPY" + bytes(range(200)),
    "control/pd.npz": b"\x93NUMPY" + bytes(50),
}
USER = b"my thesis, the only copy\n"


def _result(out: Path, files: dict[str, bytes] = FILES, kind: str = "study") -> None:
    """Write ``files`` as a result of the package at ``out`` (replacing one if there)."""
    with outdir.replacing(out, overwrite=True, kind=kind) as work:
        for rel, data in files.items():
            (work / rel).parent.mkdir(parents=True, exist_ok=True)
            (work / rel).write_bytes(data)


def _tree(folder: Path) -> dict[str, str]:
    """Every entry under ``folder``, links not followed: a file by the hash of its bytes, a
    folder as "folder", a link by its target, a special file as "special"."""
    out: dict[str, str] = {}
    for root, dirs, files in os.walk(folder):
        for name in dirs + files:
            p = Path(root) / name
            rel = str(p.relative_to(folder))
            if p.is_symlink():
                out[rel] = "-> " + os.readlink(p)
            elif p.is_dir():
                out[rel] = "folder"
            elif not p.is_file():  # a named pipe: never opened (reading one blocks)
                out[rel] = "special"
            else:
                out[rel] = hashlib.sha256(p.read_bytes()).hexdigest()
    return out


def _digest(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def _refused(action, match: str | None = None) -> str:
    """The message of the OutputError ``action()`` raises, checked to be one line."""
    with pytest.raises(OutputError) as info:
        action()
    message = str(info.value)
    assert "\n" not in message and message == " ".join(message.split())
    if match is not None:
        assert message == match
    return message


def _replace(out: Path, overwrite: bool = True, kind: str = "study") -> None:
    with outdir.replacing(out, overwrite=overwrite, kind=kind) as work:
        (work / "summary.json").write_bytes(b'{"new": true}\n')


@pytest.fixture
def user_file(tmp_path: Path) -> Path:
    path = tmp_path / "elsewhere" / "thesis.tex"
    path.parent.mkdir()
    path.write_bytes(USER)
    return path


def _leftovers(parent: Path) -> list[str]:
    return sorted(p.name for p in parent.iterdir() if p.name.startswith(".scara-"))


# ------------------------------------------------------------------ no write through a link


@pytest.mark.parametrize("points_at", ["a file", "a missing file", "a folder"])
def test_a_link_in_place_of_the_lock_file_is_refused_and_its_target_unchanged(
    tmp_path: Path, user_file: Path, points_at: str
) -> None:
    out = tmp_path / "out"
    lock = tmp_path / ".scara-lock.out"
    target = {"a file": user_file, "a missing file": tmp_path / "new.txt",
              "a folder": user_file.parent}[points_at]  # fmt: skip
    lock.symlink_to(target)
    before = _tree(user_file.parent)
    _refused(lambda: _replace(out, overwrite=False), match=str(io.link_refused(lock)))
    assert str(lock) in str(io.link_refused(lock)) and "symbolic link" in str(io.link_refused(lock))
    assert _digest(user_file) == hashlib.sha256(USER).hexdigest()
    assert _tree(user_file.parent) == before
    assert not (tmp_path / "new.txt").exists()  # O_CREAT did not make the link's target
    assert lock.is_symlink() and not out.exists()
    assert _leftovers(tmp_path) == [".scara-lock.out"]  # the link, left as it was


@pytest.mark.parametrize("how", ["a hard link", "a file of other text"])
def test_a_file_in_place_of_the_lock_file_that_is_not_a_lock_is_refused_and_unchanged(
    tmp_path: Path, user_file: Path, how: str
) -> None:
    out = tmp_path / "out"
    lock = tmp_path / ".scara-lock.out"
    if how == "a hard link":
        os.link(user_file, lock)
    else:
        lock.write_bytes(b"12 mine\n")
    message = _refused(lambda: _replace(out, overwrite=False))
    assert message == (
        f"cannot lock the output folder {out}: {lock} is not a lock file of scara (one holds "
        "only a pid); move it away, or choose another --out"
    )
    assert user_file.read_bytes() == USER
    assert lock.read_bytes() == (USER if how == "a hard link" else b"12 mine\n")
    assert not out.exists()


def test_a_lock_file_left_by_a_killed_run_is_taken_and_removed(tmp_path: Path) -> None:
    out = tmp_path / "out"
    lock = tmp_path / ".scara-lock.out"
    lock.write_bytes(b"999999\n")
    with outdir.replacing(out) as work:
        assert lock.read_bytes() == f"{os.getpid()}\n".encode()
        (work / "summary.json").write_text("{}\n")
    assert (out / "summary.json").read_text() == "{}\n" and _leftovers(tmp_path) == []


@pytest.mark.parametrize("which", ["the build folder", "the moved-aside old result"])
def test_a_link_in_place_of_a_hidden_folder_is_refused(
    tmp_path: Path, user_file: Path, monkeypatch, which: str
) -> None:
    """Their names end with 8 random characters: fixed here so that a link can be put there.
    The move-aside happens only without renameat2(RENAME_EXCHANGE)."""
    out = tmp_path / "out"
    if which == "the moved-aside old result":
        _result(out)
        monkeypatch.setenv("SCARA_TEST_NO_RENAMEAT2", "1")
    old = _tree(out) if out.exists() else None
    monkeypatch.setattr(outdir.secrets, "token_hex", lambda n: "abcd1234")
    prefix = ".scara-tmp." if which == "the build folder" else ".scara-old."
    link = tmp_path / f"{prefix}out.abcd1234"
    link.symlink_to(user_file.parent, target_is_directory=True)
    before = _tree(user_file.parent)
    _refused(lambda: _replace(out), match=str(io.link_refused(link)))
    assert _tree(user_file.parent) == before and user_file.read_bytes() == USER
    assert link.is_symlink()
    assert (_tree(out) if out.exists() else None) == old  # the previous result, or none
    assert _leftovers(tmp_path) == [link.name]


@pytest.mark.parametrize("name", [".scara-output.tmp", ".scara-output", ".scara-files",
                                  ".scara-files.tmp"])  # fmt: skip
def test_a_link_in_place_of_the_marker_or_the_file_list_is_refused(
    tmp_path: Path, user_file: Path, name: str
) -> None:
    out = tmp_path / "out"
    made: list[Path] = []

    def build() -> None:
        with outdir.replacing(out) as work:
            (work / "summary.json").write_text("{}\n")
            if (work / name).exists():
                (work / name).unlink()
            (work / name).symlink_to(user_file)
            made.append(work / name)

    message = _refused(build)
    assert message == str(io.link_refused(made[0]))
    assert user_file.read_bytes() == USER
    assert not out.exists() and _leftovers(tmp_path) == []  # the build folder was removed


# ------------------------------------------------------------------ the list of files


def test_the_file_list_holds_every_file_with_its_size_and_sha256(tmp_path: Path) -> None:
    out = tmp_path / "out"
    _result(out)
    listed = json.loads((out / manifest.MANIFEST).read_text())
    assert listed["folders"] == ["control"]
    assert listed["files"] == {
        rel: {"size": len(data), "sha256": hashlib.sha256(data).hexdigest()}
        for rel, data in FILES.items()
    }
    assert manifest.first_foreign(out) is None


def test_a_result_holding_a_note_and_a_folder_of_the_user_is_not_replaced(
    tmp_path: Path,
) -> None:
    out = tmp_path / "out"
    _result(out)
    (out / "my_notes.txt").write_bytes(b"notes\n")
    (out / "mine").mkdir()
    (out / "mine" / "data.csv").write_bytes(b"1,2\n")
    before = _tree(out)
    _refused(
        lambda: _replace(out),
        match=f"output folder {out} holds mine/, which scara did not write; refusing to "
        "replace the folder: move mine/ out of it first, or choose another --out",
    )  # "mine" sorts before "my_notes.txt"
    (out / "mine" / "data.csv").rename(tmp_path / "data.csv")
    (out / "mine").rmdir()
    _refused(lambda: _replace(out), match=f"output folder {out} holds my_notes.txt, which "
             "scara did not write; refusing to replace the folder: move my_notes.txt out of "
             "it first, or choose another --out")  # fmt: skip
    assert _tree(out) == {k: v for k, v in before.items() if not k.startswith("mine")}
    assert (tmp_path / "data.csv").read_bytes() == b"1,2\n"
    (out / "my_notes.txt").rename(tmp_path / "my_notes.txt")
    _replace(out)  # only the package's files: replaced
    assert (out / "summary.json").read_bytes() == b'{"new": true}\n'
    assert not (out / "report.md").exists() and _leftovers(tmp_path) == []
    assert (tmp_path / "my_notes.txt").read_bytes() == b"notes\n"


def _fifo(path: Path) -> None:
    os.mkfifo(path)


@pytest.mark.parametrize(
    "change, first",
    [
        (lambda out: (out / "control" / "extra.npz").write_bytes(b"x"),
         "control/extra.npz, which scara did not write"),
        (lambda out: (out / "report.md").write_bytes(b"# A STUDY\n"),
         "report.md, changed since scara wrote it"),  # the same size, other bytes
        (lambda out: (out / "report.md").write_bytes(b"# A study\nmy note\n"),
         "report.md, changed since scara wrote it"),
        (lambda out: (out / "link").symlink_to("/etc/hostname"),
         "link (a symbolic link), which scara did not write"),
        (lambda out: (out / "empty").mkdir(), "empty/, which scara did not write"),
        (lambda out: _fifo(out / "pipe"), "pipe (a special file), which scara did not write"),
        (lambda out: ((out / "a").mkdir(), (out / "b.txt").write_text("b")),
         "a/, which scara did not write"),
    ],
    ids=["file-in-sub-folder", "same-size-edit", "edit", "link", "empty-folder", "fifo",
         "first-in-sorted-order"],
)  # fmt: skip
def test_each_kind_of_foreign_entry_refuses_the_replacement(tmp_path: Path, change, first):
    out = tmp_path / "out"
    _result(out)
    change(out)
    before = _tree(out)
    message = _refused(lambda: _replace(out))
    assert message.startswith(f"output folder {out} holds {first}; refusing to replace")
    assert _tree(out) == before and _leftovers(tmp_path) == []


def test_a_file_added_while_the_new_result_is_built_is_kept(tmp_path: Path) -> None:
    out = tmp_path / "out"
    _result(out)

    def build() -> None:
        with outdir.replacing(out, overwrite=True) as work:
            (work / "summary.json").write_text("{}\n")
            (out / "late.txt").write_bytes(b"added during the run\n")

    before_add = _tree(out)
    _refused(build)
    assert (out / "late.txt").read_bytes() == b"added during the run\n"
    assert {k: v for k, v in _tree(out).items() if k != "late.txt"} == before_add
    assert _leftovers(tmp_path) == []


def test_a_result_of_an_older_version_is_replaced_only_when_it_holds_only_its_marker(
    tmp_path: Path,
) -> None:
    """No list of files (written before it existed): its files cannot be told from the
    user's, so it is refused (the safe side) unless there is nothing but the marker."""
    marker = '{"tool": "scara", "kind": "study", "version": "0.0.9", "complete": true}\n'
    only = tmp_path / "only-marker"
    only.mkdir()
    (only / outdir.MARKER).write_text(marker)
    _replace(only)
    assert (only / "summary.json").is_file() and (only / manifest.MANIFEST).is_file()
    old = tmp_path / "old"
    old.mkdir()
    (old / outdir.MARKER).write_text(marker)
    (old / "summary.json").write_text("{}\n")
    (old / "control").mkdir()
    before = _tree(old)
    _refused(
        lambda: _replace(old),
        match=(
            f"output folder {old} has no list of the files scara wrote there (a result of an "
            "older version), so they cannot be told from yours (it holds control/); refusing to "
            "replace it: move the folder away or delete it yourself, or choose another --out"
        ),
    )
    assert _tree(old) == before


@pytest.mark.parametrize("kind", ["study", "identify"])
def test_the_default_folder_is_replaced_only_when_it_holds_only_the_package_files(
    tmp_path: Path, monkeypatch, capsys, kind: str
) -> None:
    """Without --out the command line replaces its default folder when it holds a previous
    result of the same command (scara.cli._output): the list of files decides too."""
    monkeypatch.chdir(tmp_path)
    default = DEFAULT_OUT[kind]
    _result(Path(default), kind=kind)
    note = tmp_path / default / "my_notes.txt"
    note.write_bytes(b"notes\n")
    out, overwrite = _output(argparse.Namespace(out=None, overwrite=False), kind)
    assert (out, overwrite) == (default, True)
    expected = (f"output folder {default} holds my_notes.txt, which scara did not write; "
                "refusing to replace the folder: move my_notes.txt out of it first, or "
                "choose another --out")  # fmt: skip
    _refused(lambda: _replace(Path(out), overwrite, kind), match=expected)
    assert main([kind, "--no-figures", "-q"]) == 2  # the whole command: refused at once
    assert capsys.readouterr().err.splitlines() == [f"scara: error: {expected}"]
    assert note.read_bytes() == b"notes\n"
    note.unlink()
    _replace(Path(out), overwrite, kind)
    assert (tmp_path / default / "summary.json").read_bytes() == b'{"new": true}\n'


# ------------------------------------------------------------------ one-line errors


def test_a_locked_folder_is_refused_in_one_line_by_a_study_a_campaign_and_an_identification(
    tmp_path: Path, capsys
) -> None:
    out = tmp_path / "out"
    camp = _files(tmp_path)
    expected = [
        f"scara: error: output folder {out} is being written by another scara run "
        f"(pid {os.getpid()}); wait for it to end or choose another --out"
    ]
    with outdir.locked(out):
        for argv in (["study", "--scenario", str(tmp_path / "short.toml"), "--no-figures"],
                     ["campaign", str(camp), "--workers", "1"],
                     ["identify", "--no-figures"]):  # fmt: skip
            assert main([*argv, "--out", str(out)]) == 2, argv
            assert capsys.readouterr().err.splitlines() == expected, argv
    assert not out.exists() and _leftovers(tmp_path) == []


def test_a_250_character_folder_name_is_written_and_replaced(tmp_path: Path) -> None:
    out = tmp_path / ("r" * 250)
    seen: list[str] = []
    for _ in range(2):  # a new result, then its replacement
        with outdir.replacing(out, overwrite=True) as work:
            (work / "summary.json").write_text("{}\n")
            seen += [p.name for p in tmp_path.iterdir()]
    assert (out / "summary.json").read_text() == "{}\n" and _leftovers(tmp_path) == []
    hidden = [n for n in seen if n.startswith(".scara-")]
    assert {n.split(".")[1] for n in hidden} == {"scara-lock", "scara-tmp"}
    assert all(len(os.fsencode(n)) <= 255 for n in seen)


@pytest.mark.parametrize("name", ["r" * 236, "r" * 255, "é" * 127, "x" * 200 + "€" * 18])
def test_sibling_names_stay_within_name_max_and_apart(tmp_path: Path, name: str) -> None:
    """For any legal name (<= 255 bytes) the longest sibling (a prefix of 11 bytes, a suffix
    of 9) fits in 255 bytes; two names that share their head get different siblings."""
    assert len(os.fsencode(name)) <= 255
    target = tmp_path / name
    other = tmp_path / (name[:-1] + "s")
    for prefix, token in ((".scara-tmp.", "abcd1234"), (".scara-old.", "abcd1234"),
                          (".scara-lock.", ""), (".scara-partial.", "")):  # fmt: skip
        mine = outdir.sibling(target, prefix, token).name
        assert len(os.fsencode(mine)) <= 255 and mine.startswith(prefix + name[:100])
        assert outdir.sibling(other, prefix, token).name != mine
    short = tmp_path / "out"
    assert outdir.sibling(short, ".scara-tmp.", "abcd1234").name == ".scara-tmp.out.abcd1234"


def test_a_deleted_current_folder_is_one_line_naming_it(tmp_path: Path, monkeypatch, capsys):
    gone = tmp_path / "gone"
    gone.mkdir()
    monkeypatch.chdir(gone)
    gone.rmdir()
    expected = (f"cannot write the output folder results/identify: the current folder {gone} "
                "no longer exists (it was deleted); change to an existing folder, or give an "
                "absolute --out")  # fmt: skip
    _refused(lambda: outdir.resolve_target("results/identify"), match=expected)
    assert main(["identify", "--no-figures", "-q"]) == 2
    assert capsys.readouterr().err.splitlines() == [f"scara: error: {expected}"]
    _replace(tmp_path / "out")  # an absolute --out needs no current folder
    assert (tmp_path / "out" / "summary.json").is_file()
