"""``v2sf-data``: recordings, behaviour extraction and the dataset."""

from __future__ import annotations

import argparse
import json
from collections.abc import Sequence

from v2sf_data import contracts
from v2sf_data.argparsing import add_command, make_parser, run


def _contracts(args: argparse.Namespace) -> None:
    facts = {
        "control_rate_hz": contracts.CONTROL_RATE_HZ,
        "control_dt_s": contracts.CONTROL_DT_S,
        "n_stations": contracts.N_STATIONS,
        "stations": contracts.STATIONS.tolist(),
        "species": list(contracts.SPECIES),
        "fish_id_example": contracts.make_fish_id(contracts.SPECIES[0], 2),
        "tank_frame": "right-handed, metres; x along the tank, y across, z up; image y flipped",
        "curvature": "kappa*BL, dimensionless, positive counter-clockwise seen from above",
    }
    print(json.dumps(facts, indent=2))


def build_parser() -> argparse.ArgumentParser:
    parser, commands = make_parser("v2sf-data", "Recordings, behaviour extraction and the video2swimfish dataset.")
    add_command(commands, "contracts", _contracts, "Print the data contracts (time base, stations, frames) as JSON.")
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    return run(build_parser(), argv)


if __name__ == "__main__":
    raise SystemExit(main())
