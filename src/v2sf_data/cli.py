"""``v2sf-data``: recordings, behaviour extraction and the dataset."""

from __future__ import annotations

import argparse
import difflib
import json
import os
import tempfile
from collections.abc import Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from multiprocessing import get_context
from pathlib import Path

from tqdm import tqdm

from v2sf_data import contracts
from v2sf_data.argparsing import add_command, make_parser, positive_float, positive_int, run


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


def _species(text: str) -> str:
    if text in contracts.SPECIES:
        return text
    close = difflib.get_close_matches(text, contracts.SPECIES, n=1)
    hint = f"did you mean {close[0]!r}? " if close else ""
    raise argparse.ArgumentTypeError(f"unknown species {text!r} ({hint}choose from {', '.join(contracts.SPECIES)})")


def _synth(args: argparse.Namespace) -> None:
    from v2sf_data.synth import MINI_SET, SynthSettings, is_complete, recording_dir, synthesize  # heavy: cv2, av

    chosen = {"fish_per_species": args.fish_per_species, "seconds": args.seconds, "scale": args.scale, "seed": args.seed}
    chosen = {key: value for key, value in chosen.items() if value is not None}
    if args.mini and (chosen or args.species):
        flags = [f"--{key.replace('_', '-')}" for key in chosen] + (["--species"] if args.species else [])
        raise ValueError(f"--mini makes the fixed default set; drop {', '.join(flags)}")
    settings = MINI_SET if args.mini else SynthSettings(**chosen)
    _check_writable(args.out)
    requests = settings.requests(tuple(args.species or contracts.SPECIES))
    todo = [request for request in requests if not is_complete(recording_dir(args.out, request))]
    print(f"{len(requests)} recordings under {args.out}: {len(requests) - len(todo)} already there, making {len(todo)} "
          f"({settings.seconds:g} s each at scale {settings.scale:.3g}, seed {settings.seed})")
    workers = min(args.workers or os.cpu_count() or 1, max(len(todo), 1))
    with tqdm(total=len(todo), unit="fish", desc="synth") as bar:
        if workers == 1:
            for request in todo:
                bar.set_postfix_str(recording_dir(args.out, request).name)
                synthesize(args.out, request)
                bar.update()
        else:
            with ProcessPoolExecutor(workers, mp_context=get_context("spawn")) as pool:
                for future in as_completed([pool.submit(synthesize, args.out, request) for request in todo]):
                    bar.set_postfix_str(future.result().name)
                    bar.update()


def _check_writable(out: Path) -> None:
    try:
        out.mkdir(parents=True, exist_ok=True)
        with tempfile.NamedTemporaryFile(dir=out, prefix=".write-test-"):
            pass
    except OSError as exc:
        raise ValueError(f"cannot write to {out}: {exc.strerror or exc}") from None


def build_parser() -> argparse.ArgumentParser:
    parser, commands = make_parser("v2sf-data", "Recordings, behaviour extraction and the video2swimfish dataset.")
    add_command(commands, "contracts", _contracts, "Print the data contracts (time base, stations, frames) as JSON.")
    synth = add_command(commands, "synth", _synth,
                        "Make synthetic two-camera recordings with exact ground truth in the raw layout OUT/<species>/<fish_id>/.")
    synth.add_argument("out", type=Path, metavar="OUT", help="recordings root folder (created if missing)")
    synth.add_argument("--mini", action="store_true",
                       help="the embedded default set: all 6 species x 2 fish, 20 s, scale 1/3, seed 0")
    synth.add_argument("--species", type=_species, nargs="+", metavar="S", help=f"species to make (default: all: {' '.join(contracts.SPECIES)})")
    synth.add_argument("--fish-per-species", type=positive_int, metavar="N", help="fish per species (default: 1)")
    synth.add_argument("--seconds", type=positive_float, metavar="T", help="recording length in seconds (default: 20)")
    synth.add_argument("--scale", type=positive_float, metavar="F", help="image scale of the 2736x1824 cameras (default: 1/3)")
    synth.add_argument("--seed", type=int, metavar="K", help="random seed (default: 0); same seed, same bytes")
    synth.add_argument("--workers", type=positive_int, metavar="W", help="parallel processes (default: all cores)")
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    return run(build_parser(), argv)


if __name__ == "__main__":
    raise SystemExit(main())
