"""What a real-time client sent, as lines and drive keys (for the plots' Commands panel)."""
from tools import fwload

IDLE_MS = 300      # a line without terminator ends after this pause (as the firmware's reader)
REPEAT_MS = 1000   # the same key again within this long is a held key: listed once


class Transcript:
    """feed(ms, bytes) from the link, poll(ms) now and then; `entries` gets (s, text) pairs."""

    def __init__(self, entries):
        self.entries = entries
        self.keys = fwload.load("bt_cmd")[0].KEYS
        self.line = bytearray()
        self.line_ms = 0
        self.key_ms = None  # when the last listed key was last seen (None: the last entry is no key)

    def feed(self, now_ms, data):
        if not self.line and all(b in self.keys for b in data) and b"\r" not in data:
            for b in data:
                self._key(now_ms, chr(b))
            return
        for b in data:
            if b in (10, 13):
                self._end(now_ms)
            elif 32 <= b < 127 or b == 9:
                self.line.append(b)
                self.line_ms = now_ms
            elif not self.entries or self.entries[-1][1] != "(non-text bytes)":
                self._add(now_ms, "(non-text bytes)")

    def poll(self, now_ms):
        if self.line and now_ms - self.line_ms >= IDLE_MS:
            self._end(now_ms)

    def _key(self, now_ms, ch):
        last = self.entries[-1][1] if self.entries else None
        if self.key_ms is not None and last == ch and now_ms - self.key_ms < REPEAT_MS:
            self.key_ms = now_ms  # held: still the same press
            return
        self._add(now_ms, ch)
        self.key_ms = now_ms

    def _end(self, now_ms):
        text = self.line.decode("ascii").strip()
        self.line = bytearray()
        if text:
            self._add(now_ms, text)

    def _add(self, now_ms, text):
        self.entries.append((now_ms / 1000, text))
        self.key_ms = None
