"""What captured bytes contain, as JSON-ready dicts (``robot-app decode``)."""

from __future__ import annotations

import math

from drivers.hokuyo.scip import ScipError, parse_reply, parse_scan, ranges_m
from drivers.kobuki.protocol import HEADER, FrameError, checksum, decode_payload


def kobuki(data: bytes) -> dict:
    """Every frame in ``data``: its sub-payloads decoded, or the error and the byte
    offset of a broken frame; garbage between frames is counted."""
    frames, errors = [], []
    garbage = 0
    i = 0
    n = len(data)
    while i < n:
        k = data.find(HEADER, i)
        if k < 0:
            garbage += n - i
            break
        garbage += k - i
        if k + 3 > n:
            errors.append({"offset": k, "error": "frame cut off after its header"})
            break
        length = data[k + 2]
        end = k + 3 + length
        if end >= n:
            # a false header (0xAA 0x55 in data) may claim more than is left: the search
            # goes on from its next byte, so a real frame after it is still found
            errors.append({"offset": k, "error": f"frame cut off: length {length} needs "
                           f"{length + 4} bytes, {n - k} left"})
            garbage += 1
            i = k + 1
            continue
        body = data[k + 2:end]
        if checksum(body) != data[end]:
            errors.append({"offset": k, "error": f"bad checksum 0x{data[end]:02X}, expected "
                           f"0x{checksum(body):02X}"})
            garbage += 1
            i = k + 1
            continue
        try:
            subs, unknown = decode_payload(bytes(body[1:]))
            frames.append({"offset": k, "sub_payloads": subs,
                           **({"unknown_ids": unknown} if unknown else {})})
        except FrameError as exc:
            # a checksum can match by chance (1 in 256) behind a false header: what breaks
            # the protocol is no frame, and a real one may start inside it
            errors.append({"offset": k, "error": str(exc)})
            garbage += 1
            i = k + 1
            continue
        i = end + 1
    return {"frames": frames, "errors": errors, "garbage_bytes": garbage}


def _scip_item(r, offset: int) -> dict:
    item: dict = {"offset": offset, "command": r.command, "echo": r.echo,
                  "status": r.status, "ok": r.ok()}
    if r.command in ("VV", "PP", "II") and r.ok():
        item["values"] = r.values()
    elif r.command in ("GD", "GS", "MD", "MS") and r.lines:
        s = parse_scan(r)
        rng, valid = ranges_m(s)
        item.update({"start_step": s.start, "end_step": s.end,
                     "timestamp_s": s.timestamp_ms / 1000.0,
                     "ranges_m": [None if math.isnan(v) else round(float(v), 3) for v in rng],
                     "invalid": int((~valid).sum())})
        if s.remaining is not None:
            item["remaining_scans"] = s.remaining
    return item


#: the longest error text a decoded reply keeps (chars)
ERROR_CHARS = 200


def scip(data: bytes) -> dict:
    """Every reply in ``data`` (replies end with an empty line). Lines in front of a
    reply that do not belong to it are garbage, skipped and counted."""
    replies, errors = [], []
    garbage = 0
    pos = 0
    for block in data.split(b"\n\n"):
        start = pos
        pos += len(block) + 2
        lines = block.split(b"\n")
        skipped = 0
        first_error = None
        while lines and any(lines):
            if not lines[0]:
                skipped += 1
                lines = lines[1:]
                continue
            try:
                r = parse_reply(b"\n".join(lines) + b"\n")
                replies.append(_scip_item(r, start + skipped))
                garbage += skipped
                break
            except ScipError as exc:
                # a garbage line can be long: the report keeps a readable head of it
                text = str(exc)
                first_error = first_error or (text if len(text) <= ERROR_CHARS else
                                              f"{text[:ERROR_CHARS]}... ({len(text)} chars)")
                skipped += len(lines[0]) + 1
                lines = lines[1:]
        else:
            if first_error is not None:
                errors.append({"offset": start, "error": first_error})
    return {"replies": replies, "errors": errors, "garbage_bytes": garbage}
