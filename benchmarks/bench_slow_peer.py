"""A SIGSTOPped subscriber and a healthy one: how long the healthy one goes without its
messages while the stopped one's link is full, before and after `bus.qos`.

Each run (`tests/support/slow_peer.py`): a router, two listener processes, the slow one
SIGSTOPped, then this process bursts a traffic at them for 1.5 s (`streams`: a match's
every-tick traffic, 3000 rounds a second; `reliable`: a flood of the other team's
coordination beside the attackers' beliefs and coordination). The healthy listener reports,
per key it hears, the messages heard, their largest and median delay, and the largest gap
between the stamps of consecutive ones (a lost stretch).

Two variants in the same run, their runs interleaved: `before`, every key `block` at
Zenoh's default priority and a router with Zenoh's default waits (5 s before it gives up on
a stuck link) — the transport as it was; `after`, `bus.qos.delivery_of` and the project's
router (`python -m bus`, `bus.qos.ROUTER_SETTINGS`); and `nobody`, as `after` with the slow
listener left running: the same load with nobody stuck, the floor the machine's own
scheduling sets. The headline per variant and traffic: the worst hold-up, the larger of the
largest delay and the largest gap over `RUNS` runs (target: 50 ms after).

    python -m benchmarks slow_peer
    python -m benchmarks.bench_slow_peer --router tcp/127.0.0.1:7447   # the `before` router
"""

from __future__ import annotations

import argparse
import asyncio
import os
import signal
import statistics
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any, Final

from bus.qos import ROUTER_SETTINGS, Delivery, delivery_of
from bus.zenoh_transport import ZenohTransport, open_session, session_config
from tests.support.processes import PYTHON, ServiceError, Services, free_endpoint
from tests.support.slow_peer import TRAFFICS, SlowPeer, Traffic, summary

RUNS: Final = int(os.environ.get("CBRSOCCER_BENCH_SLOW_PEER_RUNS", "3"))
TARGET_MS: Final = 50.0
# Zenoh 1.x's own values of the waits `bus.qos.ROUTER_SETTINGS` sets (µs).
ZENOH_DEFAULTS: Final = {
    "transport/link/tx/queue/congestion_control/block/wait_before_close": 5_000_000,
    "transport/link/tx/queue/congestion_control/drop/wait_before_drop": 1_000,
}
EVERY_KEY_BLOCKS: Final = Delivery("block", "data")


def _every_key_blocks(_key: str) -> Delivery:
    return EVERY_KEY_BLOCKS


VARIANTS: Final[dict[str, Callable[[str], Delivery]]] = {
    "before": _every_key_blocks,
    "after": delivery_of,
    "nobody": delivery_of,
}


def main(out_dir: Path) -> dict[str, Any]:
    del out_dir
    runs: dict[tuple[str, str], list[dict[str, Any]]] = {}
    load = [os.getloadavg()[0]]
    with tempfile.TemporaryDirectory(prefix="bench-slow-peer-") as logs:
        for _ in range(RUNS):
            for traffic in TRAFFICS:
                for variant in VARIANTS:
                    runs.setdefault((variant, traffic.name), []).append(
                        _one_run(Path(logs), variant, traffic)
                    )
        load.append(os.getloadavg()[0])
    figures: dict[str, Any] = {
        "runs": RUNS,
        "target_ms": TARGET_MS,
        "router_settings": ROUTER_SETTINGS,
        "load_average": load,
    }
    for (variant, name), done in runs.items():
        figures.setdefault(variant, {})[name] = _aggregate(done)
    _print(figures)
    return figures


def _one_run(logs: Path, variant: str, traffic: Traffic) -> dict[str, Any]:
    services = Services(logs)
    try:
        if variant != "before":
            _, endpoint = services.router()
        else:
            endpoint = free_endpoint()
            router = services.start(
                "router", [PYTHON, "-m", "benchmarks.bench_slow_peer", "--router", endpoint]
            )
            router.wait_for(r"^router listening on ")
        return asyncio.run(_burst(services, endpoint, variant, traffic))
    finally:
        services.close()


async def _burst(
    services: Services, endpoint: str, variant: str, traffic: Traffic
) -> dict[str, Any]:
    publisher = ZenohTransport.open(endpoint, delivery=VARIANTS[variant])
    try:
        peers = SlowPeer(services, endpoint, time.monotonic())
        outcome = await peers.run(traffic, publisher, stop=variant != "nobody")
    except ServiceError:
        # The healthy listener never heard the end of its keys (a stall past its wait).
        return {"reported": False}
    finally:
        publisher.close()
    run = summary(outcome)
    gaps = [k["max_gap_ms"] for k in run["keys"].values()]
    return {**run, "reported": True, "max_gap_ms": max(gaps)}


def _aggregate(runs: list[dict[str, Any]]) -> dict[str, Any]:
    reported = [r for r in runs if r["reported"]]
    if not reported:
        return {"runs": len(runs), "reported": 0}
    medians = [k["median_delay_ms"] for r in reported for k in r["keys"].values()]
    return {
        "runs": len(runs),
        "reported": len(reported),
        "worst_hold_up_ms": max(max(r["max_delay_ms"], r["max_gap_ms"]) for r in reported),
        "max_delay_ms": max(r["max_delay_ms"] for r in reported),
        "max_gap_ms": max(r["max_gap_ms"] for r in reported),
        "median_delay_ms": statistics.median(medians),
        "lost": [r["lost"] for r in reported],
        "longest_put_ms": max(r["longest_put_ms"] for r in reported),
    }


def _print(figures: dict[str, Any]) -> None:
    print(f"a SIGSTOPped subscriber beside a healthy one ({RUNS} runs a cell, ms)")
    print(f"{'traffic':>9} {'variant':>7} {'hold-up':>8} {'delay':>8} {'gap':>8} "
          f"{'median':>7} {'put':>8}  lost")  # fmt: skip
    for traffic in TRAFFICS:
        for variant in VARIANTS:
            cell = figures[variant][traffic.name]
            if not cell.get("reported"):
                print(f"{traffic.name:>9} {variant:>7}  the healthy listener never reported")
                continue
            print(
                f"{traffic.name:>9} {variant:>7} {cell['worst_hold_up_ms']:>8.1f} "
                f"{cell['max_delay_ms']:>8.1f} {cell['max_gap_ms']:>8.1f} "
                f"{cell['median_delay_ms']:>7.2f} {cell['longest_put_ms']:>8.1f}  {cell['lost']}"
            )
    for traffic in TRAFFICS:
        before = figures["before"][traffic.name].get("worst_hold_up_ms")
        after = figures["after"][traffic.name].get("worst_hold_up_ms")
        if before and after:
            print(f"{traffic.name}: the worst hold-up {before / after:.0f} times shorter after")
    load = ", ".join(f"{x:.2f}" for x in figures["load_average"])
    print(f"load average (1 min) before and after: {load}")


def _router(endpoint: str) -> int:
    """A router as the transport's was before `bus.qos`: Zenoh's own waits."""
    signals = {signal.SIGTERM, signal.SIGINT}
    signal.pthread_sigmask(signal.SIG_BLOCK, signals)
    config = session_config("router", listen=(endpoint,))
    for path, value in ZENOH_DEFAULTS.items():
        config.insert_json5(path, str(value))
    session = open_session(config, f"router: cannot listen on {endpoint}")
    print(f"router listening on {endpoint}", flush=True)
    signal.sigwait(signals)
    close: Callable[[], object] = session.close
    close()
    return 0


if __name__ == "__main__":
    parser = argparse.ArgumentParser(prog="python -m benchmarks.bench_slow_peer")
    parser.add_argument("--router", required=True, metavar="ENDPOINT")
    sys.exit(_router(parser.parse_args().router))
