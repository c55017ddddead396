"""A SCIP 2.0 emulator of a URG-04LX over a pseudo-terminal.

Answers SCIP2.0, VV, PP, II, BM, QT, RS, SS, GD/GS and MD/MS (streamed at 10 Hz) from a
range profile (mm per step, 769 steps), with the real replies' geometry (682 steps
44-725, ARES 1024, AFRT 384). Faults on request: garbage, a bad check character, a
truncated reply, a stalled stream, unplug and replug.
"""

from __future__ import annotations

import time

import numpy as np

from drivers.hokuyo.scip import check_char, encode
from drivers.pty_link import PtyEmulator

VV = ["VEND:Hokuyo Automatic Co.,Ltd.", "PROD:SOKUIKI Sensor URG-04LX",
      "FIRM:3.1.00(18/Jan./2007)", "PROT:SCIP 2.0", "SERI:H0614967"]
PP = ["MODL:URG-04LX(Hokuyo Automatic Co.,Ltd.)", "DMIN:20", "DMAX:5600", "ARES:1024",
      "AMIN:44", "AMAX:725", "AFRT:384", "SCAN:600"]
STEPS = 769
SCAN_PERIOD_S = 0.1


def _kv(lines: list[str]) -> str:
    return "".join(f"{line};{check_char(line)}\n" for line in lines)


def _status(code: str) -> str:
    return f"{code}{check_char(code)}\n"


def data_lines(text: str) -> str:
    """Split encoded data into lines of at most 64 characters, each with its check."""
    return "".join(f"{text[i:i + 64]}{check_char(text[i:i + 64])}\n"
                   for i in range(0, len(text), 64))


class HokuyoEmulator(PtyEmulator):
    STREAM_FAULTS = ("garbage", "bad_check", "truncated")
    NAME = "scip-emulator"

    def __init__(self, path: str, profile_mm: np.ndarray | None = None) -> None:
        super().__init__(path)
        self.profile = (np.full(STEPS, 2000, dtype=np.int64) if profile_mm is None
                        else np.asarray(profile_mm, dtype=np.int64))
        self.laser_on = False
        self.t0 = time.monotonic()
        self._buf = b""
        self._stream: dict | None = None
        self.commands: list[str] = []

    def _on_replug(self) -> None:
        self._stream = None

    def _now_ms(self) -> int:
        return int((time.monotonic() - self.t0) * 1000) & 0xFFFFFF

    def _run(self) -> None:
        next_scan = time.monotonic()
        while not self._stop.is_set():
            with self._lock:
                self._buf += self.link.read()
                while b"\n" in self._buf:
                    line, self._buf = self._buf.split(b"\n", 1)
                    self._answer(line.rstrip(b"\r").decode("latin-1"))
                if self._stream and time.monotonic() >= next_scan and not self._stalled:
                    self._stream_frame()
                    next_scan = time.monotonic() + SCAN_PERIOD_S
            time.sleep(0.005)

    def _send(self, text: str) -> None:
        data = text.encode("latin-1")
        for f in self._faults:
            if f == "garbage":
                data = b"\x00\xffjunk\n" + data
            elif f == "bad_check" and len(data) > 30:
                i = data.rfind(b"\n", 0, len(data) - 2)
                data = data[:i - 1] + bytes([(data[i - 1] - 0x30 + 1) % 64 + 0x30]) + data[i:]
            elif f == "truncated":
                data = data[:len(data) // 2] + b"\n\n"
        self._faults.clear()
        self.link.write(data)

    def _scan_text(self, start: int, end: int, cluster: int, chars: int) -> str:
        c = max(cluster, 1)
        vals = self.profile[start:end + 1]
        if c > 1:
            pad = (-len(vals)) % c
            vals = np.concatenate([vals, np.full(pad, vals[-1])]).reshape(-1, c).min(axis=1)
        if chars == 2:
            vals = np.minimum(vals, 4095)
        return "".join(encode(int(v), chars) for v in vals)

    def _answer(self, cmd: str) -> None:
        if not cmd:
            return
        self.commands.append(cmd)
        echo = cmd + "\n"
        if cmd == "SCIP2.0":
            self._send("SCIP2.0\n0\n\n")
        elif cmd in ("VV", "PP"):
            self._send(echo + _status("00") + _kv(VV if cmd == "VV" else PP) + "\n")
        elif cmd == "II":
            ts = f"{self._now_ms():06X}"
            lines = [PP[0], f"LASR:{'ON' if self.laser_on else 'OFF'}",
                     "SCSP:Initial(600[rpm])<-Default setting by user",
                     f"MESM:{'Measuring' if self._stream else 'IDLE'}",
                     "SBPS:19200[bps]<-Default setting by user", f"TIME:{ts}",
                     "STAT:Sensor works well."]
            self._send(echo + _status("00") + _kv(lines) + "\n")
        elif cmd.startswith("BM"):
            self._send(echo + _status("02" if self.laser_on else "00") + "\n")
            self.laser_on = True
        elif cmd.startswith("QT"):
            self.laser_on = False
            self._stream = None
            self._send(echo + _status("00") + "\n")
        elif cmd.startswith("RS"):
            self.laser_on = False
            self._stream = None
            self._send(echo + _status("00") + "\n")
        elif cmd.startswith("SS"):
            self._send(echo + _status("00") + "\n")
        elif cmd[:2] in ("GD", "GS", "MD", "MS"):
            self._scan_command(cmd)
        else:
            self._send(echo + _status("0E") + "\n")

    def _scan_command(self, cmd: str) -> None:
        kind = cmd[:2]
        try:
            start, end, cluster = int(cmd[2:6]), int(cmd[6:10]), int(cmd[10:12])
            interval, count = (int(cmd[12:13]), int(cmd[13:15])) if kind in ("MD", "MS") \
                else (0, 0)
        except ValueError:
            self._send(cmd + "\n" + _status("01") + "\n")
            return
        if not 0 <= start < STEPS or not 0 <= end < STEPS:
            self._send(cmd + "\n" + _status("04") + "\n")
            return
        if end < start:
            self._send(cmd + "\n" + _status("05") + "\n")
            return
        chars = 3 if kind in ("GD", "MD") else 2
        if kind in ("GD", "GS"):
            if not self.laser_on:
                self._send(cmd + "\n" + _status("10") + "\n")
                return
            ts = encode(self._now_ms(), 4)
            self._send(cmd + "\n" + _status("00") + f"{ts}{check_char(ts)}\n"
                       + data_lines(self._scan_text(start, end, cluster, chars)) + "\n")
            return
        self.laser_on = True
        self._send(cmd + "\n" + _status("00") + "\n")
        self._stream = {"kind": kind, "start": start, "end": end, "cluster": cluster,
                        "interval": interval, "left": count, "endless": count == 0,
                        "chars": chars}

    def _stream_frame(self) -> None:
        s = self._stream
        left = 0 if s["endless"] else s["left"] - 1
        echo = f"{s['kind']}{s['start']:04d}{s['end']:04d}{s['cluster']:02d}{s['interval']}" \
               f"{left:02d}"
        ts = encode(self._now_ms(), 4)
        self._send(echo + "\n" + _status("99") + f"{ts}{check_char(ts)}\n"
                   + data_lines(self._scan_text(s["start"], s["end"], s["cluster"],
                                                s["chars"])) + "\n")
        if not s["endless"]:
            s["left"] = left
            if left <= 0:
                self._stream = None
