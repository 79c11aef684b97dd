"""What the MAVLink vehicle (`harpia sim`) and the bridge share: the link, signing, constants.

MAVLink 2 is selected before pymavlink is imported (MAVLINK20=1). With a 32-byte key both ends
sign what they send and drop what is not signed with the key: pymavlink turns an unsigned or
wrongly signed packet into BAD_DATA ("Invalid signature"), and `read` logs and counts it.
"""

from __future__ import annotations

import os

os.environ["MAVLINK20"] = "1"

import select
import time
from collections.abc import Callable
from typing import Any, Literal

from harpia.schemas.errors import InputError
from pymavlink import mavutil
from pymavlink.dialects.v20 import common as mav

MAV_CMD_DO_SPRAYER = 216  # ardupilotmega dialect; not in common
SPRAY_SERVO = 9  # DO_SET_SERVO on this servo drives the sprayer (PWM > 1500: on)
PUMP_ON_PWM, PUMP_OFF_PWM = 1900, 1100  # what SERVO_OUTPUT_RAW shows on SPRAY_SERVO
# The tank level, litres: a NAMED_VALUE_FLOAT with this name in `harpia sim`'s streams (a real
# autopilot has no tank sensor; ArduPilot's sprayer only runs its pump). A vehicle that sends it
# is the source of truth for the tank; without it the bridge estimates the tank itself.
TANK_VALUE = "TANK_L"
# The ground crew's report to the vehicle (MAV_CMD_USER_1, user-defined in MAVLink): param1 =
# litres in the tank after a refill (< 0: not refilled), param2 = 1 when the camera's lens was
# cleaned. Accepted only on the ground. The bridge sends it only to a vehicle that reports
# TANK_VALUE (i.e. `harpia sim`): a real drone's crew fills the real tank.
MAV_CMD_GROUND_CREW = mav.MAV_CMD_USER_1
HOME_ALT_M = 0.0  # the maps' ground: altitudes are relative to it
# Frames accepted for mission items: altitude relative to home, or absolute on a map at 0 m.
FRAMES = (
    mav.MAV_FRAME_GLOBAL,
    mav.MAV_FRAME_GLOBAL_RELATIVE_ALT,
    mav.MAV_FRAME_GLOBAL_INT,
    mav.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
    mav.MAV_FRAME_MISSION,
)

# The values of LogMessage.level (schemas/mission.py), so that a log line can be published as is.
LogLevel = Literal["debug", "info", "warning", "error"]
Log = Callable[[LogLevel, str], None]


def parse_key(text: str | None) -> bytes | None:
    """--mavlink-key: 64 hex characters (the 32-byte signing key), or None for no signing."""
    if text is None or text == "":
        return None
    t = text.strip()
    if len(t) != 64:
        raise InputError(f"--mavlink-key: needs 64 hex characters (32 bytes), got {len(t)}")
    try:
        return bytes.fromhex(t)
    except ValueError:
        raise InputError("--mavlink-key: not hexadecimal") from None


def open_link(url: str, source_system: int, source_component: int, key: bytes | None, log: Log) -> Any:
    """A pymavlink connection (udpin:/udpout:/tcp:/tcpin:/serial), signing set up when keyed."""
    if not any(url.startswith(p) for p in ("udp:", "udpin:", "udpout:", "udpbcast:", "tcp:", "tcpin:", "/dev/")):
        raise InputError(f"--mavlink {url!r}: expected udpin:HOST:PORT, udpout:HOST:PORT, tcp:HOST:PORT or a device")
    try:
        conn = mavutil.mavlink_connection(
            url, source_system=source_system, source_component=source_component, autoreconnect=True
        )
    except (OSError, ValueError) as e:
        raise InputError(f"--mavlink {url!r}: {e}") from None
    if key is not None:

        def unsigned(link: Any, msg_id: int) -> bool:
            return False  # nothing unsigned is accepted, not even RADIO_STATUS

        conn.setup_signing(key, sign_outgoing=True, allow_unsigned_callback=unsigned)
    return conn


class Reader:
    """Non-blocking reads; BAD_DATA (malformed bytes, bad or missing signature) logged, never raised."""

    def __init__(self, conn: Any, log: Log) -> None:
        self.conn = conn
        self.log = log
        self.bad = 0
        self.rejected_signature = 0
        self._last_log = 0.0
        self.udp = isinstance(conn, mavutil.mavudp)

    def _drop_partial(self) -> None:
        """Over UDP a frame never spans datagrams: bytes left when nothing more parses are the
        truncated tail of a bad datagram. Dropped, so that they do not swallow the next frames
        (pymavlink's parser is written for byte streams)."""
        p = self.conn.mav
        if p.buf_len() > 0:
            self._bad(f"dropped {p.buf_len()} bytes of a truncated MAVLink frame")
            p.buf = bytearray()
            p.buf_index = 0
            p.expected_length = mav.HEADER_LEN_V1 + 2

    def wait(self, timeout: float) -> None:
        """Sleep until input arrives on the link or `timeout` passes (select on the socket)."""
        fd = getattr(self.conn, "fd", None)
        if fd is None:
            time.sleep(timeout)
            return
        try:
            select.select([fd], [], [], timeout)
        except (OSError, ValueError):
            time.sleep(timeout)

    def read(self, limit: int = 200) -> list[Any]:
        out: list[Any] = []
        for _ in range(limit):
            try:
                m = self.conn.recv_msg()
            except (OSError, mav.MAVError, ValueError, IndexError) as e:  # a broken datagram
                self._bad(f"unreadable MAVLink input: {e}")
                continue
            if m is None:
                if self.udp:
                    self._drop_partial()
                break
            if m.get_type() == "BAD_DATA":
                reason = str(getattr(m, "reason", ""))
                if "signature" in reason.lower():
                    self.rejected_signature += 1
                if "Bad prefix" not in reason or self.bad % 100 == 0:
                    self._bad(f"ignored MAVLink packet: {reason}")
                else:
                    self.bad += 1
                continue
            out.append(m)
        return out

    def _bad(self, text: str) -> None:
        self.bad += 1
        now = time.monotonic()
        if now - self._last_log > 0.5 or self.bad < 20:  # a flood does not flood the log
            self._last_log = now
            self.log("warning", f"{text} ({self.bad} bad packets so far)")
