"""Which commit holds the files a result was made from, from the tree id its "+changes (tree
1a2b3c4)" names (``experiments.comparison.commit``): a device machine's copy of the working tree
keeps the git of its session's first commit, so the figures it makes name that commit with
"+changes" even when the tree sent was exactly a later commit's.

    python -m experiments.which_commit 1a2b3c4 [--repo .] [--last 500]

Prints the matching commits (newest first, short id and subject), or says there is none among
the last ``--last`` commits (the tree was then one no commit holds: uncommitted changes).
Exit 0 when one matches, 1 when none does, 2 on bad input.
"""

from __future__ import annotations

import argparse
import pathlib
import re
import subprocess
import sys

from experiments.comparison import commit_tree_id


def matching(repo: pathlib.Path, tree: str, last: int) -> list[str]:
    """The commits among HEAD's last ``last`` whose files (results/ aside) have tree id ``tree``."""
    revs = subprocess.run(["git", "rev-list", f"--max-count={last}", "HEAD"], capture_output=True, text=True,
                          cwd=repo, check=True).stdout.split()
    return [rev for rev in revs if commit_tree_id(repo, rev) == tree[:7]]


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("tree", help="the tree id a result's commit names (at least 7 hex digits)")
    parser.add_argument("--repo", default=str(pathlib.Path(__file__).resolve().parent.parent))
    parser.add_argument("--last", type=int, default=500, help="how many of HEAD's commits to look through")
    args = parser.parse_args(argv)
    if not re.fullmatch(r"[0-9a-f]{7,40}", args.tree):
        parser.exit(2, f"error: the tree id must be 7 to 40 lower-case hex digits, got {args.tree!r}\n")
    if args.last < 1:
        parser.exit(2, f"error: --last must be at least 1, got {args.last}\n")
    repo = pathlib.Path(args.repo)
    try:
        found = matching(repo, args.tree, args.last)
    except subprocess.CalledProcessError as err:
        parser.exit(2, f"error: {repo} is not a git checkout with commits ({err.cmd[1]} failed)\n")
    for rev in found:
        print(subprocess.run(["git", "log", "-1", "--format=%h %s", rev], capture_output=True, text=True,
                             cwd=repo).stdout.strip())
    if not found:
        print(f"no commit among the last {args.last} holds tree {args.tree}", file=sys.stderr)
    return 0 if found else 1


if __name__ == "__main__":
    sys.exit(main())
