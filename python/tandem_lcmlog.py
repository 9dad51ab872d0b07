"""Read lcm-logger logs in pure Python: no lcm module, no numpy.

An lcm-logger log is a sequence of events, each a big-endian header

    uint32 sync word 0xEDA1DA01, int64 event number, int64 timestamp (µs),
    int32 channel length, int32 data length

followed by the channel name and the message bytes. Every length is checked against the file
before anything is sliced: an event is taken only when its lengths are in range (channel 1-999
printable ASCII bytes, data >= 0), it ends inside the file and the next event's sync word follows
it (or the file ends). Anything else is damage: the reader scans on for the next sync word and
counts the bytes it skipped, as tandem's C++ reader (common/src/log_io.cpp) does, including its
repair of a sync word with one damaged byte where an event is expected. So a log cut off
mid-write gives every event up to the cut.

    import tandem_lcmlog
    with tandem_lcmlog.LogReader("run.lcm") as log:
        for ev in log:                       # Event(eventnum, timestamp, channel, data, offset)
            msg = tandem_lcmlog.decode(ev)   # a tandem.* message (lcm-gen -p types), by fingerprint
        print(log.stats)                     # events, bytes skipped, damaged regions, truncated

`python3 -m tandem_lcmlog LOG` prints the events per channel and the state of the file.
"""

import mmap
import os
import struct
import sys
from collections import Counter, namedtuple

MAGIC = 0xEDA1DA01
_MAGIC_BYTES = struct.pack(">I", MAGIC)
_HEADER = struct.Struct(">Iqqii")  # sync, event number, timestamp, channel length, data length
HEADER_SIZE = _HEADER.size  # 28
MAX_CHANNEL = 999

Event = namedtuple("Event", "eventnum timestamp channel data offset")


class NotALogError(ValueError):
    """Bytes, but not one event in them: not an lcm-logger log."""


class DecodeError(ValueError):
    """An event whose data is not a message of a known type (or is cut short)."""


class LogStats:
    """What reading a log found: events, and the bytes that were not part of one."""

    def __init__(self, file_bytes=0):
        self.file_bytes = file_bytes
        self.events = 0
        self.bytes_skipped = 0
        self.damaged_regions = []  # [offset, bytes] of each run of skipped bytes
        self.repaired_headers = 0  # events whose sync word had one damaged byte
        self.truncated = False  # the file ends inside an event

    @property
    def complete(self):
        return self.bytes_skipped == 0 and self.repaired_headers == 0

    def __repr__(self):
        state = "complete" if self.complete else "DAMAGED"
        return (
            f"LogStats({state}, events={self.events}, bytes_skipped={self.bytes_skipped}, "
            f"damaged_regions={self.damaged_regions}, repaired_headers={self.repaired_headers}, "
            f"truncated={self.truncated})"
        )


def _near_magic(buf, pos):
    """The sync word at pos with at most one damaged byte (pos + 4 <= len(buf))."""
    return sum(buf[pos + i] == _MAGIC_BYTES[i] for i in range(4)) >= 3


def iter_events(buf, stats=None):
    """The events of the log bytes buf (bytes, bytearray, memoryview or mmap), in file order.

    stats, a LogStats, is filled in as the reader goes; complete once the iterator is exhausted.
    """
    size = len(buf)
    st = stats if stats is not None else LogStats()
    st.file_bytes = size
    pos = 0
    expected = True  # pos is where the previous good event ended (or the file's start)
    in_damage = False

    def damage(at, n):
        nonlocal in_damage
        st.bytes_skipped += n
        if in_damage:
            st.damaged_regions[-1][1] += n
        else:
            st.damaged_regions.append([at, n])
        in_damage = True

    while pos + HEADER_SIZE <= size:
        sync, eventnum, timestamp, chlen, datalen = _HEADER.unpack_from(buf, pos)
        if sync != MAGIC and not (expected and _near_magic(buf, pos)):
            # resynchronise: on to the next exact sync word (or the end of the file)
            nxt = buf.find(_MAGIC_BYTES, pos + 1)
            nxt = size if nxt < 0 else nxt
            damage(pos, nxt - pos)
            pos = nxt
            expected = False
            continue
        end = pos + HEADER_SIZE + max(chlen, 0) + max(datalen, 0)
        ok = 0 < chlen <= MAX_CHANNEL and datalen >= 0 and end <= size
        if ok:
            channel = bytes(buf[pos + HEADER_SIZE : pos + HEADER_SIZE + chlen])
            ok = all(0x20 <= c < 0x7F for c in channel)
        if ok and end + 4 <= size:
            ok = _near_magic(buf, end)
        if not ok:
            damage(pos, 1)
            pos += 1
            expected = False
            continue
        if sync != MAGIC:
            st.repaired_headers += 1
        in_damage = False
        expected = True
        data = bytes(buf[pos + HEADER_SIZE + chlen : end])
        st.events += 1
        yield Event(eventnum, timestamp, channel.decode("ascii"), data, pos)
        pos = end
    if pos < size:  # a tail too short for a header: a recorder stopped mid-write
        damage(pos, size - pos)
        st.truncated = True
    elif in_damage:
        st.truncated = True  # the file ends in skipped bytes: its last event was cut off
    if st.events == 0 and size > 0:
        raise NotALogError(f"not an lcm-logger log (no event in {size} bytes)")


class LogReader:
    """A log file, memory-mapped (the file is never read into memory whole).

    Iterate it for its events; .stats says what the last full pass found.
    """

    def __init__(self, path):
        self.path = os.fspath(path)
        self.stats = LogStats()
        self._file = open(self.path, "rb")
        size = os.fstat(self._file.fileno()).st_size
        self._map = mmap.mmap(self._file.fileno(), 0, access=mmap.ACCESS_READ) if size else b""

    def __iter__(self):
        self.stats = LogStats()
        try:
            yield from iter_events(self._map, self.stats)
        except NotALogError as e:
            raise NotALogError(f"'{self.path}' is {e}") from None

    def close(self):
        if isinstance(self._map, mmap.mmap):
            self._map.close()
        self._file.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def read_events(path):
    """Every event of the log at path, as a list (with the reader's stats as .stats)."""
    with LogReader(path) as log:
        events = list(log)
        return events, log.stats


_types_by_fingerprint = None


def message_types():
    """{packed fingerprint: class} of every type of the `tandem` package (lcm-gen -p)."""
    global _types_by_fingerprint
    if _types_by_fingerprint is None:
        import tandem  # the lcm-gen -p package, installed beside this module

        found = {}
        for name in dir(tandem):
            cls = getattr(tandem, name)
            if isinstance(cls, type) and hasattr(cls, "_get_packed_fingerprint"):
                found[cls._get_packed_fingerprint()] = cls
        _types_by_fingerprint = found
    return _types_by_fingerprint


def decode(event_or_data, cls=None):
    """The message in an Event (or its data bytes): of type cls, or of the tandem type whose
    fingerprint its first 8 bytes are. DecodeError for an unknown fingerprint or short data."""
    data = event_or_data.data if isinstance(event_or_data, Event) else event_or_data
    if len(data) < 8:
        raise DecodeError(f"{len(data)} bytes: shorter than a fingerprint")
    if cls is None:
        cls = message_types().get(bytes(data[:8]))
        if cls is None:
            raise DecodeError(f"no tandem type has the fingerprint {bytes(data[:8]).hex()}")
    try:
        return cls.decode(bytes(data))
    except (struct.error, ValueError) as e:  # cut short, or another type's fingerprint
        raise DecodeError(f"not a {cls.__name__} ({len(data)} bytes): {e}") from None


def main(argv=None):
    argv = sys.argv[1:] if argv is None else argv
    if len(argv) != 1 or argv[0] in ("-h", "--help"):
        asked = bool(argv) and argv[0] in ("-h", "--help")
        print("usage: python3 -m tandem_lcmlog LOG  (events per channel, and the file's state)",
              file=sys.stdout if asked else sys.stderr)
        return 0 if asked else 2
    try:
        with LogReader(argv[0]) as log:
            counts = Counter(ev.channel for ev in log)
            stats = log.stats
    except (OSError, NotALogError) as e:
        print(f"tandem_lcmlog: {e}", file=sys.stderr)
        return 1
    for channel in sorted(counts):
        print(f"{channel} {counts[channel]}")
    print(stats)
    return 0


if __name__ == "__main__":
    sys.exit(main())
