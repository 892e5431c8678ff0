"""The warm-up's parts: a part it does not know is refused with the valid ones named.

(Each part's work is run by ``make test``'s warm-up stage, two processes at once; every test
that starts a backend relies on its cache.)"""

from __future__ import annotations

import pytest

from sim.errors import InvalidInputError
from sim.warmup import WarmPart, warm_up


def test_an_unknown_part_is_refused_with_the_valid_ones() -> None:
    with pytest.raises(InvalidInputError) as err:
        warm_up(part="everything")  # type: ignore[arg-type]
    assert err.value.value == "everything"
    assert all(p.value in err.value.expected for p in WarmPart)
