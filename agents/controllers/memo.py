"""A bounded memo for values that depend only on a few small arrays: the MPC's model
predicts over horizons of beam positions, and a controller on a path it has seen before
finds each horizon's response already made."""

DEFAULT_ENTRIES = 4096
"""Entries kept before the memo starts afresh, so that keys that never return cannot
grow it without bound."""


class ArrayMemo:
    """``memo.get(array, compute)``: ``compute()`` once per distinct content of the key
    array (compared byte for byte, with its shape), then the stored value."""

    def __init__(self, entries=DEFAULT_ENTRIES):
        self.entries = int(entries)
        self._values = {}

    def get(self, array, compute):
        key = (array.shape, array.tobytes())
        value = self._values.get(key)
        if value is None:
            if len(self._values) >= self.entries:
                self._values.clear()
            value = self._values[key] = compute()
        return value
