"""What an MCAP file can be trusted with: a record-by-record scan that checks every CRC.

    s = scan("runs/x/bag/bag_0.mcap")
    s.damage        # [] for a sound file; else where (byte offset) and what is wrong
    s.cut_at        # the offset where a file cut short (a killed run) ends, else None
    s.messages      # (offset of its chunk, Message) of every message the CRCs prove good

The `mcap` library's readers either skip CRCs or stop at the first problem with a raw
exception (struct.error, ZstdError, UnicodeDecodeError ...). A run's bag must never give wrong
numbers silently, and ``--resume`` must keep every good chunk of a damaged file, so the scan is
done here, with mcap's own record parsers and its chunk decoder (CRC checked), in three parts:

- chunks: decompressed and checked against their CRC; a chunk that fails is dropped and the
  scan goes on with the next record (its length field is still good);
- the data section: its CRC (in the DataEnd record) covers everything before it -- the
  message indexes included;
- the summary section: its CRC (in the footer) covers the schemas, channels, statistics and
  indexes that seeking readers (Foxglove, ros2 bag) use.

A record whose header (opcode, length) is broken puts the reader out of step: everything from
there on is dropped. A file whose last bytes are not the MCAP magic was cut short (the expected
end of a killed run, not damage); one that ends with the magic but breaks off before its footer
is damaged.
"""

from __future__ import annotations

import struct
import zlib
from dataclasses import dataclass, field
from io import BytesIO
from pathlib import Path

from mcap.data_stream import ReadDataStream
from mcap.opcode import Opcode
from mcap.records import (
    Attachment,
    AttachmentIndex,
    Channel,
    Chunk,
    ChunkIndex,
    DataEnd,
    Footer,
    Header,
    Message,
    MessageIndex,
    Metadata,
    MetadataIndex,
    Schema,
    Statistics,
    SummaryOffset,
)
from mcap.stream_reader import breakup_chunk
from mcap.writer import MCAP0_MAGIC

# Far above the recorder's 64 KiB chunks; a length beyond it is a broken record header.
MAX_RECORD = 256 * 1024 * 1024
_HEAD = struct.Struct("<BQ")
_FOOTER_BODY = 8 + 8 + 4


@dataclass
class Damage:
    offset: int       # byte offset of the record that is wrong
    reason: str

    def __str__(self) -> str:
        return f"byte {self.offset}: {self.reason}"


@dataclass
class Scan:
    path: Path
    schemas: dict[int, Schema] = field(default_factory=dict)
    channels: dict[int, Channel] = field(default_factory=dict)
    messages: list[tuple[int, Message]] = field(default_factory=list)
    damage: list[Damage] = field(default_factory=list)
    cut_at: int | None = None          # a file cut short ends here
    chunks: int = 0                    # chunks read
    chunks_dropped: int = 0
    bytes_dropped: int = 0             # beyond a broken record header (nothing after is read)
    has_footer: bool = False

    @property
    def sound(self) -> bool:
        """Complete and undamaged: every record present and every CRC right."""
        return self.has_footer and not self.damage and self.cut_at is None

    def summary(self) -> str:
        """One line: what is wrong with the file (empty for a sound one)."""
        parts = [str(d) for d in self.damage[:3]]
        if len(self.damage) > 3:
            parts.append(f"{len(self.damage) - 3} more problem(s)")
        if self.cut_at is not None and not self.damage:
            parts.append(f"cut short at byte {self.cut_at}")
        return "; ".join(parts)


# Records read here, and records only parsed to check them (the recorder's indexes, summary).
_READ = {Opcode.CHUNK: Chunk, Opcode.SCHEMA: Schema, Opcode.CHANNEL: Channel,
         Opcode.DATA_END: DataEnd, Opcode.FOOTER: Footer}
_CHECKED = {Opcode.HEADER: Header, Opcode.MESSAGE_INDEX: MessageIndex,
            Opcode.CHUNK_INDEX: ChunkIndex, Opcode.ATTACHMENT: Attachment,
            Opcode.ATTACHMENT_INDEX: AttachmentIndex, Opcode.STATISTICS: Statistics,
            Opcode.METADATA: Metadata, Opcode.METADATA_INDEX: MetadataIndex,
            Opcode.SUMMARY_OFFSET: SummaryOffset}


def _parse(opcode: int, body: bytes):
    """The record of one opcode from its body bytes (mcap's parsers); None for one that is only
    checked (indexes, statistics, attachments) or a user extension (0x80 and up)."""
    stream = ReadDataStream(BytesIO(body))
    if opcode == Opcode.MESSAGE:
        return Message.read(stream, len(body))
    if opcode in _READ:
        return _READ[opcode].read(stream)
    if opcode in _CHECKED:
        _CHECKED[opcode].read(stream)
        return None
    if opcode >= 0x80:      # reserved for user extensions: skipped, as the spec says
        return None
    raise ValueError(f"unknown record type 0x{opcode:02x}")


def _why(exc: Exception) -> str:
    text = str(exc).splitlines()[0][:160] if str(exc) else ""
    return f"{type(exc).__name__}{': ' + text if text else ''}"


def scan(path: str | Path) -> Scan:
    """Read every record of an MCAP file, checking every CRC it carries (see the module)."""
    path = Path(path)
    out = Scan(path)
    size = path.stat().st_size
    with open(path, "rb") as f:
        magic = f.read(len(MCAP0_MAGIC))
        if magic == MCAP0_MAGIC:
            _Records(f, size, out).read()
        elif len(magic) < len(MCAP0_MAGIC) and MCAP0_MAGIC.startswith(magic):
            out.cut_at = 0
        else:
            out.damage.append(Damage(0, "not an MCAP file (its first 8 bytes are not the MCAP "
                                        "magic)"))
    return out


# Records whose damage leaves the scan in step (their length field is still good): it goes on
# with the next record. Any other (a footer, DataEnd or unknown type in the wrong place) does
# not: everything from there on is dropped.
_SKIPPABLE = frozenset({Opcode.CHUNK, Opcode.MESSAGE_INDEX, Opcode.CHUNK_INDEX,
                        Opcode.STATISTICS, Opcode.METADATA, Opcode.METADATA_INDEX,
                        Opcode.SUMMARY_OFFSET, Opcode.SCHEMA, Opcode.CHANNEL})


class _Records:
    """One pass over the records of a file after its magic, into ``out``: where the pass is,
    the data section's CRC so far, and the summary section read so far (its schemas and
    channels are kept apart, in ``later``, until the footer's CRC proves them good)."""

    def __init__(self, f, size: int, out: Scan) -> None:
        self.f, self.size, self.out = f, size, out
        f.seek(max(0, size - len(MCAP0_MAGIC)))
        self.ends_with_magic = size >= 2 * len(MCAP0_MAGIC) and f.read() == MCAP0_MAGIC
        f.seek(len(MCAP0_MAGIC))
        self.pos = len(MCAP0_MAGIC)
        self.data_crc = zlib.crc32(MCAP0_MAGIC)
        self.in_data = True
        self.summary_start: int | None = None
        self.summary_bytes = bytearray()
        self.later = Scan(out.path)

    def read(self) -> None:
        """Every record up to the footer, or up to where the file cannot be followed."""
        while (record := self._next()) is not None:
            head, opcode, length, body = record
            parsed, in_step = self._parsed(opcode, body)
            if not in_step:
                return
            self._checksum(head, opcode, body)
            if not self._take(parsed, head, body, length):
                return
            self.pos += _HEAD.size + length

    def _broken(self, reason: str) -> None:
        """The file cannot be followed from here: damage in a file that ends with the magic,
        else the end of a file cut short."""
        if self.ends_with_magic:
            self.out.damage.append(Damage(self.pos, reason))
            self.out.bytes_dropped = self.size - self.pos
        else:
            self.out.cut_at = self.pos

    def _next(self) -> tuple[bytes, int, int, bytes] | None:
        """(header bytes, opcode, length, body) of the record at ``pos``; None where the file
        breaks off or a header is out of step (said through ``_broken``)."""
        head = self.f.read(_HEAD.size)
        if len(head) < _HEAD.size:
            self._broken("the file breaks off before its footer")
            return None
        opcode, length = _HEAD.unpack(head)
        if length > MAX_RECORD or self.pos + _HEAD.size + length > self.size:
            self._broken(f"a record header says {length} bytes follow (record type "
                         f"0x{opcode:02x}): the file is out of step from here")
            return None
        return head, opcode, length, self.f.read(length)

    def _parsed(self, opcode: int, body: bytes) -> tuple[object, bool]:
        """The record (None for one only checked, or damaged) and whether the pass is still in
        step; a record that does not parse is damage."""
        try:
            return _parse(opcode, body), True
        except Exception as exc:  # noqa: BLE001 - any parse failure is damage, said here
            out = self.out
            if opcode == Opcode.CHUNK:
                out.chunks += 1
                out.chunks_dropped += 1
            out.damage.append(Damage(self.pos, f"record type 0x{opcode:02x} does not parse "
                                               f"({_why(exc)})"))
            if opcode not in _SKIPPABLE:
                out.bytes_dropped = self.size - self.pos
                return None, False
            return None, True

    def _checksum(self, head: bytes, opcode: int, body: bytes) -> None:
        """Add a record to the data section's CRC (up to DataEnd) or to the summary section's
        bytes (after it, up to the footer)."""
        if self.in_data and opcode != Opcode.DATA_END:
            self.data_crc = zlib.crc32(head, self.data_crc)
            self.data_crc = zlib.crc32(body, self.data_crc)
        if self.summary_start is not None and opcode != Opcode.FOOTER:
            self.summary_bytes += head + body

    def _take(self, record: object, head: bytes, body: bytes, length: int) -> bool:
        """Keep what a record holds; False once the pass is over (the footer)."""
        if isinstance(record, Chunk):
            self._chunk(record)
        elif isinstance(record, DataEnd):
            self._data_end(record, length)
        elif isinstance(record, Footer):
            self._footer(record, head, body)
            return False
        elif record is not None:
            _take(self.later if self.summary_start is not None else self.out, self.pos, record)
        return True

    def _chunk(self, record: Chunk) -> None:
        """A chunk's messages, schemas and channels, if it passes its CRC; else it is dropped."""
        out = self.out
        out.chunks += 1
        try:
            inner = breakup_chunk(record, validate_crc=True)
        except Exception as exc:  # noqa: BLE001 - a bad chunk is dropped, said here
            out.chunks_dropped += 1
            out.damage.append(Damage(self.pos, f"chunk fails its check ({_why(exc)}): its "
                                               f"messages are dropped"))
            inner = []
        for rec in inner:
            _take(out, self.pos, rec)

    def _data_end(self, record: DataEnd, length: int) -> None:
        """The end of the data section: check its CRC; the summary section starts after it."""
        if record.data_section_crc not in (0, self.data_crc) and not self.out.damage:
            # (With a damaged chunk found already, the mismatch says nothing new.)
            self.out.damage.append(Damage(self.pos, "the data section's CRC does not match (a "
                                                    "record outside the chunks is damaged)"))
        self.in_data = False
        self.summary_start = self.pos + _HEAD.size + length

    def _footer(self, record: Footer, head: bytes, body: bytes) -> None:
        """The footer: check the summary section's CRC; its schemas and channels count once
        it holds."""
        out = self.out
        out.has_footer = True
        if record.summary_crc != 0 and record.summary_start:
            crc = zlib.crc32(head + body[:_FOOTER_BODY - 4], zlib.crc32(bytes(self.summary_bytes)))
            if crc != record.summary_crc:
                out.damage.append(Damage(record.summary_start, "the summary section's CRC does "
                                                               "not match (its index, used by "
                                                               "seeking readers, is damaged)"))
                return
        for sid, schema in self.later.schemas.items():
            out.schemas.setdefault(sid, schema)
        for cid, channel in self.later.channels.items():
            out.channels.setdefault(cid, channel)


def _take(out: Scan, pos: int, rec) -> None:
    if isinstance(rec, Schema):
        out.schemas.setdefault(rec.id, rec)
    elif isinstance(rec, Channel):
        out.channels.setdefault(rec.id, rec)
    elif isinstance(rec, Message):
        out.messages.append((pos, rec))
