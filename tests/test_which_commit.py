"""A device copy's figures name its stale commit "+changes (tree ...)": the tree id names the
commit that holds the same files, results/ aside."""

from __future__ import annotations

import subprocess

import pytest

from experiments import which_commit
from experiments.comparison import commit_tree_id, tree_id


def _git(repo, *args):
    return subprocess.run(["git", *args], cwd=repo, check=True, capture_output=True, text=True).stdout.strip()


@pytest.fixture
def repo(tmp_path):
    _git(tmp_path, "init", "-q")
    _git(tmp_path, "config", "user.email", "t@t")
    _git(tmp_path, "config", "user.name", "t")
    (tmp_path / "code.py").write_text("a = 1\n")
    (tmp_path / "results").mkdir()
    (tmp_path / "results" / "r.json").write_text("{}\n")
    (tmp_path / ".gitignore").write_text("runs/\n")
    _git(tmp_path, "add", "-A")
    _git(tmp_path, "commit", "-qm", "first")
    return tmp_path


def test_the_tree_id_is_the_files_not_the_index_and_leaves_results_aside(repo, capsys):
    first = _git(repo, "rev-parse", "--short", "HEAD")
    assert tree_id(repo) == commit_tree_id(repo, "HEAD")
    # results, ignored files: the same tree
    (repo / "results" / "r.json").write_text('{"rows": []}\n')
    (repo / "runs").mkdir()
    (repo / "runs" / "log.jsonl").write_text("x\n")
    assert tree_id(repo) == commit_tree_id(repo, "HEAD")
    # code changed and a new file not yet added: another tree, no commit holds it yet
    (repo / "code.py").write_text("a = 2\n")
    (repo / "new.py").write_text("b = 1\n")
    changed = tree_id(repo)
    assert changed != commit_tree_id(repo, "HEAD")
    assert _git(repo, "status", "--porcelain", "--", "new.py") == "?? new.py"  # (its own index: git's untouched)
    assert which_commit.main([changed, "--repo", str(repo)]) == 1
    assert capsys.readouterr().err.strip() == f"no commit among the last 500 holds tree {changed}"
    # once committed (results changed besides), the tree names that commit, not the first
    (repo / "results" / "r.json").write_text('{"rows": [1]}\n')
    _git(repo, "add", "-A")
    _git(repo, "commit", "-qm", "second")
    assert which_commit.main([changed, "--repo", str(repo)]) == 0
    second = _git(repo, "rev-parse", "--short", "HEAD")
    assert capsys.readouterr().out.splitlines() == [f"{second} second"] and second != first


@pytest.mark.parametrize("ignored", [True, False])
def test_the_wheels_a_device_call_carries_are_never_in_the_tree(repo, ignored):
    # ignored here (where a pathspec excluding them made git refuse the add: no tree id), or
    # not known to a device copy's git: either way the tree is the commit's
    if ignored:
        (repo / ".gitignore").write_text("runs/\n.whl/\n")
        _git(repo, "commit", "-qam", "ignore the wheels")
    (repo / ".whl").mkdir()
    (repo / ".whl" / "brax-0.14.2-py3-none-any.whl").write_bytes(b"PK")
    assert tree_id(repo) == commit_tree_id(repo, "HEAD")
    (repo / "code.py").write_text("a = 3\n")
    assert tree_id(repo) not in (None, commit_tree_id(repo, "HEAD"))


def test_bad_input_is_refused_in_one_line(repo, tmp_path_factory, capsys):
    for argv, message in ((["XYZ"], "the tree id must be 7 to 40 lower-case hex digits, got 'XYZ'"),
                          (["abcdef1", "--last", "0"], "--last must be at least 1, got 0"),
                          (["abcdef1", "--repo", str(tmp_path_factory.mktemp("bare"))], "is not a git checkout")):
        with pytest.raises(SystemExit) as exit_info:
            which_commit.main(argv + ([] if "--repo" in argv else ["--repo", str(repo)]))
        assert exit_info.value.code == 2
        err = capsys.readouterr().err
        assert len(err.strip().splitlines()) == 1 and message in err
