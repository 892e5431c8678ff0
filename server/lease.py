"""Operator control: the lease. Only its holder moves the capsule; everyone may observe.

A client takes the lease when it is free and gets a random token (:data:`TOKEN_BYTES` bytes from
:mod:`secrets`, ≥ 128 bits) that every lease-gated command must carry: the client id is public
(it is in every state), so the id alone proves nothing. Taking again what one holds, and
releasing, need the token too. Tokens are compared in constant time, and never leave this
module except in the reply to the ``take`` that created them (not in state, events or
recordings). A token dies with its lease: a later lease gets a new one. The
lease frees itself when the holder's liveliness token ``magcap/alive/client/<id>`` disappears
(its process died, or its network went away): the backend subscribes to those tokens. A lease
taken by a client whose token the backend has never seen is freed after ``grace_s`` [s], so a
client that cannot declare a token (or a typo'd id) cannot lock everyone out forever; the grace
covers the race between a fresh console declaring its token and taking the lease.

Thread-safe: its own lock, so that lease checks never wait for the simulation.
"""

from __future__ import annotations

import hmac
import secrets
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from enum import StrEnum

from server.protocol import TOKEN_BYTES, RejectCode

DEFAULT_GRACE_S = 3.0
"""How long [s] a lease may be held without the holder's liveliness token being seen."""


class LeaseChange(StrEnum):
    """Why the lease changed hands without a command (reported on ``magcap/events``)."""

    TOKEN_LOST = "token_lost"
    """The holder's liveliness token disappeared."""
    NO_TOKEN = "no_token"
    """The holder's liveliness token never appeared within the grace period."""


@dataclass(frozen=True)
class LeaseDecision:
    """The outcome of a take or a release."""

    accepted: bool
    code: RejectCode | None = None
    reason: str | None = None
    token: str | None = None
    """The lease token, on a granted take only."""


@dataclass(frozen=True)
class LeaseLoss:
    """A lease freed by the backend: who lost it, and why."""

    client: str
    change: LeaseChange

    @property
    def reason(self) -> str:
        if self.change is LeaseChange.TOKEN_LOST:
            return f"lease of {self.client!r} freed: its liveliness token disappeared"
        return f"lease of {self.client!r} freed: no liveliness token seen for it"


class LeaseManager:
    """Who holds the lease, and which clients are alive."""

    def __init__(
        self, grace_s: float = DEFAULT_GRACE_S, clock: Callable[[], float] = time.monotonic
    ) -> None:
        self.grace_s = grace_s
        self._clock = clock
        self._lock = threading.Lock()
        self._holder: str | None = None
        self._token: str | None = None
        self._taken_at_s = 0.0
        self._alive: set[str] = set()

    @property
    def holder(self) -> str | None:
        """The client id holding the lease, None when free."""
        return self._holder

    def is_holder(self, client: str | None, token: str | None) -> bool:
        """Whether ``client`` holds the lease and ``token`` is its token."""
        held, valid = self._holder, self._token
        return (
            client is not None
            and client == held
            and token is not None
            and valid is not None
            and hmac.compare_digest(token.encode(), valid.encode())
        )

    def valid_token(self, token: str | None) -> bool:
        """Whether ``token`` is the current lease's token (constant-time)."""
        valid = self._token
        return (
            token is not None
            and valid is not None
            and hmac.compare_digest(token.encode(), valid.encode())
        )

    def alive(self) -> frozenset[str]:
        """Client ids whose liveliness tokens are currently seen."""
        with self._lock:
            return frozenset(self._alive)

    def take(self, client: str, token: str | None = None) -> LeaseDecision:
        """Grant a free lease (a fresh token); a held one only to its holder with its token."""
        with self._lock:
            if self._holder is not None:
                if self.is_holder(client, token):
                    return LeaseDecision(True, token=self._token)
                return LeaseDecision(
                    False,
                    RejectCode.LEASE_HELD,
                    f"the lease is held by {self._holder!r}; it must release it first"
                    + (" (taking it again needs its token)" if client == self._holder else ""),
                )
            self._taken_at_s = self._clock()
            self._holder = client
            self._token = secrets.token_urlsafe(TOKEN_BYTES)
            return LeaseDecision(True, token=self._token)

    def release(self, client: str, token: str | None = None) -> LeaseDecision:
        with self._lock:
            if self._holder is None:
                return LeaseDecision(True)  # idempotent: nothing to release
            if not self.is_holder(client, token):
                return LeaseDecision(
                    False,
                    RejectCode.NOT_LEASE_HOLDER,
                    f"the lease is held by {self._holder!r}: releasing it needs its token",
                )
            self._free()
            return LeaseDecision(True)

    def _free(self) -> None:
        self._holder = None
        self._token = None

    def token_appeared(self, client: str) -> None:
        with self._lock:
            self._alive.add(client)

    def token_disappeared(self, client: str) -> LeaseLoss | None:
        """Record a vanished token; the lost lease when ``client`` held it."""
        with self._lock:
            self._alive.discard(client)
            if self._holder == client:
                self._free()
                return LeaseLoss(client, LeaseChange.TOKEN_LOST)
            return None

    def expire(self) -> LeaseLoss | None:
        """Free a lease whose holder's token has not been seen within the grace period."""
        with self._lock:
            holder = self._holder
            if holder is None or holder in self._alive:
                return None
            if self._clock() - self._taken_at_s < self.grace_s:
                return None
            self._free()
            return LeaseLoss(holder, LeaseChange.NO_TOKEN)

    def reason_not_holder(self, client: str | None, token: str | None = None) -> str:
        """Why ``client`` (with ``token``) may not move things."""
        if self._holder is None:
            return "nobody holds the lease: take it (magcap/cmd/lease) before sending commands"
        if client == self._holder:
            what = "no lease token" if token is None else "a wrong lease token"
            return f"{what}: only the lease holder, with the token its take returned, may send this"
        return f"only the lease holder ({self._holder!r}) may send this command"
