"""`cbrsoccer cases dump|retrieve|check`: see the case base, query it, validate case files."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

from cbr.casebase import CaseBase
from cbr.errors import CaseFileError, CBRError
from cbr.loader import check_files, default_case_files
from cbr.model import Case
from cbr.problems import parse_problems
from cbr.retrieval import Retrieval


def configure(parser: argparse.ArgumentParser) -> None:
    sub = parser.add_subparsers(
        dest="cases_command", metavar="COMMAND", required=True, parser_class=type(parser)
    )
    dump = sub.add_parser("dump", help="print the expanded case base as JSON")
    _case_files_option(dump)
    retrieve = sub.add_parser("retrieve", help="retrieve a case for each problem in FILE")
    retrieve.add_argument("file", help="a JSON problem or list of problems; - for standard input")
    retrieve.add_argument(
        "--explain", action="store_true", help="say for every case the first test it failed"
    )
    retrieve.add_argument(
        "--engine", choices=("fast", "reference"), default="fast", help="retrieval engine"
    )
    _case_files_option(retrieve)
    check = sub.add_parser("check", help="validate case files (default: the packaged ones)")
    check.add_argument("files", nargs="*", type=Path, help="case files (TOML)")


def _case_files_option(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--cases", nargs="+", type=Path, metavar="FILE", help="case files instead of the packaged"
    )


def run(args: argparse.Namespace) -> int:
    try:
        if args.cases_command == "check":
            return _check(args.files or default_case_files())
        case_base = CaseBase.load(args.cases)
        if args.cases_command == "dump":
            _print({"cases": [case_to_json(c) for c in case_base]})
            return 0
        return _retrieve(case_base, args)
    except CaseFileError as error:
        for line in error.errors:
            print(line, file=sys.stderr)
        return 2
    except CBRError as error:
        print(f"cbrsoccer cases: {error}", file=sys.stderr)
        return 2


def _check(files: list[Path]) -> int:
    errors = check_files(files)
    for line in errors:
        print(line, file=sys.stderr)
    if errors:
        return 2
    count = len(CaseBase.load(files))
    print(f"{len(files)} case file(s) valid: {count} cases with their symmetric versions")
    return 0


def _retrieve(case_base: CaseBase, args: argparse.Namespace) -> int:
    from cbr.fast import FastRetriever
    from cbr.reference import ReferenceRetriever

    source = "standard input" if args.file == "-" else args.file
    try:
        text = sys.stdin.read() if args.file == "-" else Path(args.file).read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as error:
        print(f"cbrsoccer cases retrieve: cannot read {source}: {error}", file=sys.stderr)
        return 2
    try:
        problems, is_list = parse_problems(text)
    except CBRError as error:
        print(f"cbrsoccer cases retrieve: {source}: {error}", file=sys.stderr)
        return 2
    reference = ReferenceRetriever(case_base)
    engine = reference if args.engine == "reference" else FastRetriever(case_base)
    results = []
    for problem in problems:
        result = retrieval_to_json(engine.retrieve(problem))
        if args.explain:
            result["explain"] = [
                {"id": v.case_id, "test": v.test, "detail": v.detail}
                for v in reference.explain(problem)
            ]
        results.append(result)
    _print(results if is_list else results[0])
    return 0


def case_to_json(case: Case) -> dict[str, Any]:
    return {
        "id": case.id,
        "defending_goal": case.defending_goal,
        "ball": list(case.ball),
        "ball_scope": list(case.ball_scope),
        "robots": [list(r) for r in case.robots],
        "opponents": [{"offset": list(o.offset), "scope": list(o.scope)} for o in case.opponents],
        "ball_path": [
            {"start": list(s.start), "end": list(s.end), "rmin": s.rmin, "rmax": s.rmax}
            for s in case.ball_path
        ],
        "actions": [[a.as_list() for a in seq] for seq in case.actions],
        "source": case.source,
    }


def retrieval_to_json(retrieval: Retrieval) -> dict[str, Any]:
    best = retrieval.retrieved
    return {
        "retrieved": best.id if best else None,
        "correspondence": retrieval.correspondence,
        "candidates": [
            {
                "id": c.id,
                "similarity": c.similarity,
                "cost": c.cost,
                "restrictions": c.restrictions,
                "teammates": c.teammates,
                "interval": c.interval,
            }
            for c in retrieval.candidates
        ],
    }


def _print(document: object) -> None:
    json.dump(document, sys.stdout, indent=2)
    sys.stdout.write("\n")
