"""A sample's MCAP Message records as one numpy record, so a whole chunk is encoded at once.

Every topic's message has a fixed size (fixed names, fixed array lengths), so the records of
one trajectory sample (one Message per topic, back to back) form a numpy structured dtype
with a field for each value that changes: ``"<topic number>.<field>"`` for ``sequence``,
``log_time``, ``publish_time``, the header stamp ``sec``/``nanosec`` and the JointState
arrays ``position``/``velocity``. Everything else (opcode, record length, channel id, names,
array lengths, padding) is constant and filled once from a template row.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from inertia_study.io.codecs.jointstate_layout import JointStateLayout
from inertia_study.io.codecs.mcap_bulk import MESSAGE_HEADER, message_header_dtype

CONSTANT_FIELDS = ("opcode", "length", "channel_id")


class TopicLayouts(Protocol):
    """A topic's message layouts, as a recording's ``Topic`` (io/writers/recording_topics.py) has them."""

    @property
    def named(self) -> JointStateLayout:
        """The message layout with the names filled in."""
        ...

    @property
    def unnamed(self) -> JointStateLayout:
        """The message layout with an empty ``name`` array."""
        ...


@dataclass(frozen=True)
class SampleRecords:
    """The records of one sample.

    Attributes:
        dtype: the numpy record of one sample (``itemsize`` bytes).
        starts: byte offset of each topic's Message record in it.
        template: one row with every constant byte filled in.
        variable: the fields that change from sample to sample.

    """

    dtype: np.dtype
    starts: list[int]
    template: np.ndarray
    variable: list[str]

    @property
    def size(self) -> int:
        """Bytes per sample."""
        return self.dtype.itemsize


def layout_fields(layout: JointStateLayout, at: int) -> dict[str, tuple]:
    """Numpy fields of one Message record starting at byte ``at``: header, stamp, arrays."""
    fields: dict[str, tuple] = dict(message_header_dtype(at))
    payload = at + MESSAGE_HEADER
    fields["sec"] = ("<i4", payload + layout.sec)
    fields["nanosec"] = ("<u4", payload + layout.nanosec)
    for name, where in layout.arrays.items():
        fields[name] = (("<f8", (layout.lengths[name],)), payload + where)
    return fields


def sample_records(topics: Sequence[TopicLayouts], channel_ids: Sequence[int], *, named: bool) -> SampleRecords:
    """The records of one sample; ``named`` picks each topic's layout with its names."""
    layouts = [topic.named if named else topic.unnamed for topic in topics]
    names, formats, offsets, starts = [], [], [], []
    at = 0
    for number, layout in enumerate(layouts):
        starts.append(at)
        for name, (fmt, offset) in layout_fields(layout, at).items():
            names.append(f"{number}.{name}")
            formats.append(fmt)
            offsets.append(offset)
        at += MESSAGE_HEADER + len(layout.template)
    dtype = np.dtype({"names": names, "formats": formats, "offsets": offsets, "itemsize": at})
    template = np.zeros(1, dtype=dtype)
    raw = template.view(np.uint8)
    for number, (layout, start, channel_id) in enumerate(zip(layouts, starts, channel_ids, strict=True)):
        raw[start + MESSAGE_HEADER: start + MESSAGE_HEADER + len(layout.template)] = np.frombuffer(layout.template, np.uint8)
        template[f"{number}.opcode"] = 0x05
        template[f"{number}.length"] = MESSAGE_HEADER - 9 + len(layout.template)
        template[f"{number}.channel_id"] = channel_id
    variable = [name for name in names if name.split(".", 1)[1] not in CONSTANT_FIELDS]
    return SampleRecords(dtype=dtype, starts=starts, template=template, variable=variable)


def filled(records: SampleRecords, count: int) -> np.ndarray:
    """``count`` rows of the template, bytes copied (a structured copy skips the bytes between fields)."""
    rows = np.empty(count, dtype=records.dtype)
    rows.view(np.uint8).reshape(count, records.size)[:] = records.template.view(np.uint8)
    return rows


def first_record(named: SampleRecords, row: np.ndarray) -> np.ndarray:
    """The named records of the sample ``row`` (a one-element array of the unnamed dtype)."""
    first = filled(named, 1)
    for name in named.variable:
        first[name] = row[name]
    return first
