"""MAVLink messages as a link receives them (packed by a sender, parsed back), for the
link's unit tests."""
import os

os.environ.setdefault("MAVLINK20", "1")
from pymavlink.dialects.v20 import ardupilotmega as mav  # noqa: E402

SYS = 3          # the scripted autopilot's sysid


def rx(msg, sysid=SYS, compid=1, key=None):
    """``msg`` as the link receives it from (sysid, compid): packed (signed with ``key``)
    and parsed back."""
    enc = mav.MAVLink(None, sysid, compid)
    if key is not None:
        enc.signing.secret_key = key
        enc.signing.sign_outgoing = True
        enc.signing.timestamp = 1
    p = mav.MAVLink(None, 0, 0)
    p.robust_parsing = True
    (m,) = p.parse_buffer(msg.pack(enc))
    return m


def ack(cmd, result, sysid=SYS):
    return rx(mav.MAVLink_command_ack_message(cmd, result), sysid)
