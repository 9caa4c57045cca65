from __future__ import annotations

import asyncio
import logging
from collections.abc import Callable

import pytest

from bus import codec
from bus.errors import EncodeError, KeyExprError, TransportError
from bus.keys import MatchKeys
from bus.memory import MemoryBus, MemoryTransport
from bus.messages import Message, MotorCommand, SimStatus
from bus.transport import Transport

K = MatchKeys("m")


def cmd(robot: str, tick: int) -> MotorCommand:
    return MotorCommand(sender=robot, time=tick * 0.1, tick=tick, action="walk", vx=100.0)


async def settle() -> None:
    """Let every delivery already scheduled on the loop run (deliveries are call_soon)."""
    for _ in range(5):
        await asyncio.sleep(0)


class Inbox:
    def __init__(self) -> None:
        self.got: list[tuple[str, Message]] = []

    def __call__(self, key: str, message: Message) -> None:
        self.got.append((key, message))


async def test_delivery_happens_on_the_loop_not_inside_publish() -> None:
    bus = MemoryBus()
    a, b = bus.transport("a"), bus.transport("b")
    inbox = Inbox()
    b.subscribe(K.cmd_all, inbox, MotorCommand)
    a.publish(K.cmd("attack-1"), cmd("attack-1", 1))
    assert inbox.got == []
    await settle()
    assert inbox.got == [(K.cmd("attack-1"), cmd("attack-1", 1))]
    assert a.stats.published[K.cmd("attack-1")] == 1
    assert b.stats.delivered[K.cmd("attack-1")] == 1


async def test_order_is_publication_order_then_declaration_order() -> None:
    bus = MemoryBus()
    pub, sub = bus.transport("pub"), bus.transport("sub")
    seen: list[tuple[str, int]] = []

    def recorder(name: str) -> Callable[[str, MotorCommand], None]:
        return lambda key, message: seen.append((name, message.tick))

    sub.subscribe(K.cmd_all, recorder("first"), MotorCommand)
    sub.subscribe(K.cmd("attack-1"), recorder("second"), MotorCommand)
    for tick in range(3):
        pub.publish(K.cmd("attack-1"), cmd("attack-1", tick))
    await settle()
    assert seen == [
        ("first", 0),
        ("second", 0),
        ("first", 1),
        ("second", 1),
        ("first", 2),
        ("second", 2),
    ]


async def test_a_process_hears_its_own_publications() -> None:
    bus = MemoryBus()
    only = bus.transport()
    inbox = Inbox()
    only.subscribe(K.sim_event, inbox, Message)
    status = SimStatus("sim", 0.0, 0, 0, False, "lockstep")
    only.publish(K.sim_event, status)
    await settle()
    assert inbox.got == [(K.sim_event, status)]


async def test_without_loopback_a_process_hears_others_but_not_itself() -> None:
    bus = MemoryBus()
    robot = bus.transport("robot", loopback=False)
    mate = bus.transport("mate")
    heard_by_robot, heard_by_mate = Inbox(), Inbox()
    robot.subscribe(K.sim_event, heard_by_robot, Message)
    mate.subscribe(K.sim_event, heard_by_mate, Message)
    own = SimStatus("robot", 0.0, 0, 0, False, "lockstep")
    other = SimStatus("mate", 0.1, 1, 0, False, "lockstep")
    robot.publish(K.sim_event, own)
    mate.publish(K.sim_event, other)
    await settle()
    assert heard_by_robot.got == [(K.sim_event, other)]
    assert heard_by_mate.got == [(K.sim_event, own), (K.sim_event, other)]


async def test_wildcards_select_keys() -> None:
    bus = MemoryBus()
    pub, sub = bus.transport(), bus.transport()
    inbox = Inbox()
    sub.subscribe(K.cmd_all, inbox, MotorCommand)
    pub.publish(K.cmd("attack-2"), cmd("attack-2", 0))
    pub.publish(K.percept("attack-2"), cmd("attack-2", 1))
    await settle()
    assert [key for key, _ in inbox.got] == [K.cmd("attack-2")]


async def test_garbage_and_unexpected_types_are_dropped_and_counted(
    caplog: pytest.LogCaptureFixture,
) -> None:
    bus = MemoryBus()
    pub, sub = bus.transport(), bus.transport()
    inbox = Inbox()
    sub.subscribe(K.cmd_all, inbox, MotorCommand)
    key = K.cmd("attack-1")
    with caplog.at_level(logging.WARNING, logger="bus"):
        pub.publish_raw(key, b"\xc1")
        pub.publish_raw(key, b"\xc1")
        pub.publish(key, SimStatus("sim", 0.0, 0, 0, False, "lockstep"))
        pub.publish(key, cmd("attack-1", 4))
        await settle()
    assert inbox.got == [(key, cmd("attack-1", 4))]
    assert dict(sub.stats.dropped) == {(key, "not_msgpack"): 2, (key, "unexpected_type"): 1}
    assert sub.stats.dropped_total() == 3
    assert sub.stats.dropped_total("not_msgpack") == 2
    # Logged once per kind, not once per message.
    assert [record.getMessage() for record in caplog.records] == [
        f"dropped a message on {key} (not_msgpack): not msgpack: invalid format byte",
        f"dropped a message on {key} (unexpected_type): SimStatus where MotorCommand was expected",
    ]


@pytest.mark.usefixtures("lenient")  # it checks that the failure is survived
async def test_a_failing_handler_does_not_stop_the_next_deliveries() -> None:
    bus = MemoryBus()
    pub, sub = bus.transport(), bus.transport()
    inbox = Inbox()

    def broken(key: str, message: MotorCommand) -> None:
        raise RuntimeError("bug")

    sub.subscribe(K.cmd_all, broken, MotorCommand)
    sub.subscribe(K.cmd_all, inbox, MotorCommand)
    pub.publish(K.cmd("attack-1"), cmd("attack-1", 1))
    await settle()
    assert inbox.got == [(K.cmd("attack-1"), cmd("attack-1", 1))]
    assert sub.stats.dropped[(K.cmd("attack-1"), "handler_error")] == 1


async def test_a_closed_subscription_gets_nothing_more_even_if_already_scheduled() -> None:
    bus = MemoryBus()
    pub, sub = bus.transport(), bus.transport()
    inbox = Inbox()
    subscription = sub.subscribe(K.cmd_all, inbox, MotorCommand)
    pub.publish(K.cmd("attack-1"), cmd("attack-1", 1))
    subscription.close()
    subscription.close()
    await settle()
    assert inbox.got == []


async def test_liveliness_history_changes_and_close() -> None:
    bus = MemoryBus()
    robot, sim = bus.transport("robot"), bus.transport("sim")
    changes: list[tuple[str, bool]] = []
    early = robot.declare_liveliness(K.alive("attack", 1, "x"))
    sim.subscribe_liveliness(K.alive_all(), lambda key, alive: changes.append((key, alive)))
    await settle()
    assert changes == [(early.key, True)]
    late = robot.declare_liveliness(K.alive("attack", 2, "y"))
    early.close()
    await settle()
    assert changes[1:] == [(late.key, True), (early.key, False)]
    robot.close()
    await settle()
    assert changes[3:] == [(late.key, False)]
    assert bus.alive_keys() == []


async def test_liveliness_without_history_hears_only_changes() -> None:
    bus = MemoryBus()
    robot, sim = bus.transport(), bus.transport()
    changes: list[tuple[str, bool]] = []
    robot.declare_liveliness(K.alive("attack", 1, "x"))
    sim.subscribe_liveliness(
        K.alive_all(), lambda key, alive: changes.append((key, alive)), history=False
    )
    await settle()
    assert changes == []


async def test_two_tokens_on_one_key_are_one_presence() -> None:
    bus = MemoryBus()
    a, b, sim = bus.transport(), bus.transport(), bus.transport()
    changes: list[tuple[str, bool]] = []
    sim.subscribe_liveliness(K.alive_all(), lambda key, alive: changes.append((key, alive)))
    key = K.alive("attack", 1, "x")
    a.declare_liveliness(key)
    b.declare_liveliness(key)
    a.close()
    await settle()
    assert changes == [(key, True)]
    b.close()
    await settle()
    assert changes == [(key, True), (key, False)]


async def test_a_closed_transport_counts_publications_and_refuses_subscriptions() -> None:
    bus = MemoryBus()
    gone = bus.transport("gone")
    gone.close()
    gone.close()
    gone.publish(K.sim_event, cmd("a", 0))
    assert gone.stats.dropped[(K.sim_event, "closed")] == 1
    with pytest.raises(TransportError) as raised:
        gone.subscribe(K.sim_event, Inbox(), Message)
    assert str(raised.value) == "transport 'gone' is closed"


def test_publishing_on_a_wildcard_is_a_key_error() -> None:
    bus = MemoryBus(schedule=lambda callback: callback())
    with pytest.raises(KeyExprError) as raised:
        bus.transport().publish(K.cmd_all, cmd("a", 0))
    assert str(raised.value) == "key 'cbrsoccer/m/sim/cmd/*' must not contain wildcards"


def test_a_custom_scheduler_decides_when_deliveries_run() -> None:
    pending: list[Callable[[], None]] = []
    bus = MemoryBus(schedule=pending.append)
    pub, sub = bus.transport(), bus.transport()
    inbox = Inbox()
    sub.subscribe(K.cmd_all, inbox, MotorCommand)
    pub.publish(K.cmd("attack-1"), cmd("attack-1", 1))
    pub.publish(K.cmd("attack-1"), cmd("attack-1", 2))
    assert inbox.got == []
    # Run them in reverse: a reordering fault, decided by the scheduler and not the bus.
    for deliver in reversed(pending):
        deliver()
    assert [message.tick for _, message in inbox.got] == [2, 1]  # type: ignore[attr-defined]


def test_messages_go_through_the_codec() -> None:
    delivered: list[Message] = []
    bus = MemoryBus(schedule=lambda callback: callback())
    transport: MemoryTransport = bus.transport()
    transport.subscribe(K.sim_status, lambda key, message: delivered.append(message), Message)
    status = SimStatus("sim", 0.5, 5, 1, True, "lockstep", ("attack-1",))
    transport.publish(K.sim_status, status)
    assert delivered == [codec.decode(codec.encode(status))]
    assert delivered[0] is not status


def test_the_memory_transport_is_a_transport() -> None:
    # mypy checks the assignment; at run time it must at least have the whole interface.
    transport: Transport = MemoryBus().transport()
    for name in ("publish", "publish_raw", "subscribe", "declare_liveliness",
                 "subscribe_liveliness", "close", "stats"):  # fmt: skip
        assert hasattr(transport, name)


def test_a_message_nobody_subscribes_to_is_counted_but_not_encoded() -> None:
    bus = MemoryBus(schedule=lambda callback: callback())
    a, b = bus.transport("a"), bus.transport("b")
    unencodable = MotorCommand("attack-1", 0.0, 1, "walk", vx=complex(1, 1))  # type: ignore[arg-type]
    a.publish(K.cmd("attack-1"), unencodable)
    assert a.stats.published[K.cmd("attack-1")] == 1
    inbox = Inbox()
    sub = b.subscribe(K.cmd_all, inbox, MotorCommand)
    with pytest.raises(EncodeError, match=r"^cannot encode MotorCommand: "):
        a.publish(K.cmd("attack-1"), unencodable)
    a.publish(K.cmd("attack-1"), cmd("attack-1", 2))
    sub.close()
    a.publish(K.cmd("attack-1"), cmd("attack-1", 3))
    assert inbox.got == [(K.cmd("attack-1"), cmd("attack-1", 2))]
    assert a.stats.published[K.cmd("attack-1")] == 3
