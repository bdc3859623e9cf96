"""Freeze one fish of a dataset for the committed-baseline test (tests/v2sf_eval/test_committed_baselines.py).

    python benchmarks/baseline_fixture.py --fish brown_trout_001 [--source DATASET]

Copies the dataset's card, the fish's rows of every table and its asset folder into
``tests/fixtures/baseline_fish/dataset`` (under a megabyte, no videos), so the test can
re-evaluate a committed baseline policy on that fish without building the mini set, and
compare with the numbers of the committed result. Run it again after rebuilding the
dataset and retraining the baselines.
"""

from __future__ import annotations

import argparse
import shutil
from pathlib import Path

import pyarrow.compute as pc
import pyarrow.parquet as pq

from loaders import dataset_root

FIXTURE = Path(__file__).resolve().parents[1] / "tests" / "fixtures" / "baseline_fish" / "dataset"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--source", help="the dataset the baselines were scored on (default: the embedded set)")
    parser.add_argument("--fish", required=True, help="the fish to freeze")
    args = parser.parse_args()
    source = dataset_root(args.source)
    if FIXTURE.exists():
        shutil.rmtree(FIXTURE)
    (FIXTURE / "data").mkdir(parents=True)
    shutil.copy2(source / "README.md", FIXTURE / "README.md")
    for table in sorted((source / "data").glob("*.parquet")):
        rows = pq.read_table(table)
        pq.write_table(rows.filter(pc.equal(rows["fish_id"], args.fish)), FIXTURE / "data" / table.name)
    species = args.fish.rsplit("_", 1)[0]
    shutil.copytree(source / "assets" / species / args.fish, FIXTURE / "assets" / species / args.fish,
                    ignore=shutil.ignore_patterns("mesh.glb"))
    size = sum(path.stat().st_size for path in FIXTURE.rglob("*") if path.is_file())
    print(f"wrote {FIXTURE} ({size / 1e6:.2f} MB)")


if __name__ == "__main__":
    main()
