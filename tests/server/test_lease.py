"""The lease: take, release, and freed when the holder's liveliness token goes."""

from __future__ import annotations

from server.lease import LeaseChange, LeaseManager
from server.protocol import RejectCode


class Clock:
    def __init__(self) -> None:
        self.t = 0.0

    def __call__(self) -> float:
        return self.t


def test_take_release_and_hand_over() -> None:
    lease = LeaseManager()
    assert lease.holder is None and "nobody" in lease.reason_not_holder("a")
    first = lease.take("a")
    assert first.accepted and first.token is not None
    again = lease.take("a", first.token)  # idempotent for the holder with its token
    assert again.accepted and again.token == first.token
    refused = lease.take("b")
    assert (
        not refused.accepted and refused.code is RejectCode.LEASE_HELD and "'a'" in refused.reason
    )
    assert refused.token is None
    wrong = lease.release("b")
    assert not wrong.accepted and wrong.code is RejectCode.NOT_LEASE_HOLDER
    assert lease.is_holder("a", first.token) and not lease.is_holder("b", first.token)
    assert not lease.is_holder(None, first.token)
    assert lease.release("a", first.token).accepted and lease.holder is None
    assert lease.release("a").accepted  # nothing to release is fine
    assert lease.take("b").accepted and lease.holder == "b"


def test_the_holder_id_without_its_token_claims_nothing() -> None:
    """The id is public (it is in every state): taking, releasing or acting in its name
    needs the token the take returned."""
    lease = LeaseManager()
    token = lease.take("a").token
    assert token is not None and len(token) >= 22  # >= 128 bits of URL-safe base64
    assert not lease.take("a").accepted and lease.take("a").code is RejectCode.LEASE_HELD
    assert not lease.take("a", token[:-1] + ("A" if token[-1] != "A" else "B")).accepted
    forged = lease.release("a")
    assert not forged.accepted and forged.code is RejectCode.NOT_LEASE_HOLDER
    assert "token" in forged.reason and lease.holder == "a"
    assert not lease.is_holder("a", None) and not lease.is_holder("a", "x" * len(token))
    assert "no lease token" in lease.reason_not_holder("a", None)
    assert "wrong lease token" in lease.reason_not_holder("a", "nope")


def test_a_token_dies_with_its_lease() -> None:
    lease = LeaseManager()
    old = lease.take("a").token
    assert lease.release("a", old).accepted
    new = lease.take("a").token
    assert new != old and lease.is_holder("a", new) and not lease.is_holder("a", old)
    assert not lease.valid_token(old) and lease.valid_token(new)
    assert lease.release("a", new).accepted
    other = lease.take("c").token
    assert other not in (None, old, new) and not lease.is_holder("c", new)


def test_lease_is_freed_when_the_holder_token_disappears() -> None:
    lease = LeaseManager()
    lease.token_appeared("a")
    lease.token_appeared("b")
    assert lease.take("a").accepted
    assert lease.token_disappeared("b") is None and lease.holder == "a"
    loss = lease.token_disappeared("a")
    assert loss is not None and loss.change is LeaseChange.TOKEN_LOST and lease.holder is None
    assert "liveliness token disappeared" in loss.reason
    assert lease.alive() == frozenset()


def test_a_lease_without_a_token_expires_after_the_grace() -> None:
    clock = Clock()
    lease = LeaseManager(grace_s=3.0, clock=clock)
    assert lease.take("ghost").accepted
    clock.t = 2.9
    assert lease.expire() is None
    clock.t = 3.1
    loss = lease.expire()
    assert loss is not None and loss.change is LeaseChange.NO_TOKEN and lease.holder is None
    # With its token seen, a holder keeps the lease however long.
    lease.token_appeared("real")
    assert lease.take("real").accepted
    clock.t = 1000.0
    assert lease.expire() is None and lease.holder == "real"
